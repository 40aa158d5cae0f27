"""cable_mj: N fixed robots steer one object through elastic cables, without talking.

MuJoCo models, an analytic twin, a dm_control-style suite and learned decentralised
controllers (genetic fuzzy and Q-learning) after Sathyan, Cohen & Ma (IJAIA 2019).
"""

import os

# MuJoCo picks its GL backend on first import: headless software EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

from cable_mj.registration import register_envs  # noqa: E402

register_envs()
