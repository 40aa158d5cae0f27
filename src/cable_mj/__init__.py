"""cable_mj: N fixed robots steer one object through elastic cables, without talking.

MuJoCo models, an analytic twin, a dm_control-style suite and learned decentralised
controllers (genetic fuzzy and Q-learning) after Sathyan, Cohen & Ma (IJAIA 2019).
"""

import os

from cable_mj.gl import settle_backend

# MuJoCo picks its GL backend on first import: headless software EGL unless the user chose one.
settle_backend()
# OpenMP threads that spin after a parallel region (numba's twin kernel, torch's own pool) made
# every torch op of PPO training ~20x slower in CPU time on a shared machine; passive threads
# sleep instead. Read when an OpenMP runtime loads, so it is set before torch or numba start one.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.2.0"

from cable_mj import compat  # noqa: E402
from cable_mj.envs.registration import register_envs  # noqa: E402

compat.install()
register_envs()
