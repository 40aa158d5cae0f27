"""Which OpenGL backend MuJoCo renders with, settled before anything imports mujoco.

``import cable_mj`` picks headless software EGL unless the user chose a backend with
``MUJOCO_GL``. A value neither MuJoCo nor dm_control knows would make ``import mujoco`` itself
raise, so every command would die with a traceback, even those that never render: such a
value is remembered and replaced by ``disabled``, and :func:`check_rendering` turns it into a
one-line error where rendering starts. :func:`check_rendering` also renders one tiny frame, so
a backend that cannot work here (glfw without a display, osmesa without libOSMesa) fails
before the simulation, in one line, instead of after it with a page of OpenGL errors.
"""

from __future__ import annotations

import os
import warnings

from cable_mj.errors import CableMJError

#: Values both MuJoCo and dm_control accept on Linux (dm_control knows no "glx").
BACKENDS = ("egl", "osmesa", "glfw")
OFF = ("disable", "disabled", "off", "false", "0")
ON = ("", "enable", "enabled", "on", "true", "1")  # glfw
#: The user's MUJOCO_GL when it was not a backend (None: it was fine).
REJECTED: str | None = None


def settle_backend() -> None:
    """Default to EGL; set aside an unknown ``MUJOCO_GL`` (see the module docstring)."""
    global REJECTED
    value = os.environ.setdefault("MUJOCO_GL", "egl")
    backend = value.lower().strip()
    if backend not in BACKENDS + OFF + ON:
        REJECTED = value
        os.environ["MUJOCO_GL"] = "disabled"
    elif backend in ON + ("glfw",) and not os.environ.get("DISPLAY"):
        # glfw warns on import that there is no display, on every command: check_rendering says it once
        warnings.filterwarnings("ignore", module="glfw")


def check_rendering() -> None:
    """Raise a one-line :class:`CableMJError` unless MuJoCo can render a frame here."""
    if REJECTED is not None:
        raise CableMJError(
            f"MUJOCO_GL={REJECTED!r} is not an OpenGL backend; use one of {', '.join(BACKENDS)} (egl: headless)"
        )
    backend = os.environ.get("MUJOCO_GL", "").lower().strip()
    if backend in OFF:
        raise CableMJError(f"rendering is switched off (MUJOCO_GL={backend}); set MUJOCO_GL=egl to render headless")
    import mujoco

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # glfw warns before it fails; the error below says it all
            model = mujoco.MjModel.from_xml_string("<mujoco/>")
            with mujoco.Renderer(model, 16, 16) as renderer:
                renderer.render()
    except Exception as err:  # every GL backend fails its own way (FatalError, NullFunctionError, ...)
        hint = (
            " (no display: DISPLAY is not set)" if backend in ON + ("glfw",) and not os.environ.get("DISPLAY") else ""
        )
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CableMJError(
            f"cannot render with MUJOCO_GL={backend or 'glfw'}{hint}: {first[:160]}; MUJOCO_GL=egl renders headless"
        ) from None
