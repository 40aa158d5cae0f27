"""Test-session setup: headless software rendering and passive OpenMP threads, chosen before
anything imports mujoco or torch."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as cable_mj/__init__.py, in case torch loads first
