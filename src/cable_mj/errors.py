"""The one exception type users see: a bad input, named in one line."""


class CableMJError(ValueError):
    """Invalid user input (robot count, target, voltage, controller file, ...).

    The CLI prints ``str(error)`` as a single line and exits with status 2, so the message
    must name the offending value and what was expected.
    """
