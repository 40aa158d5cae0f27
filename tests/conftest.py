"""Test-session setup: headless software rendering, chosen before anything imports mujoco."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
