"""The one exception type users see: a bad input, named in one line."""


class CableMJError(ValueError):
    """Invalid user input (robot count, target, voltage, controller file, ...).

    The CLI prints ``str(error)`` as a single line and exits with status 2, so the message
    must name the offending value and what was expected.
    """


class CableMJOptionError(CableMJError, TypeError):
    """An unknown keyword argument: also the ``TypeError`` Python raises for one, so that a
    wrapper probing for an optional keyword (TorchRL's ``GymEnv`` passes ``frameskip``) retries
    without it, as it does for any other environment."""
