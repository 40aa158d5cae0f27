"""cable_mj: N fixed robots steer one object through elastic cables, without talking.

MuJoCo models, an analytic twin, a dm_control-style suite and learned decentralised
controllers (genetic fuzzy and Q-learning) after Sathyan, Cohen & Ma (IJAIA 2019).
"""

from cable_mj.gl import settle_backend

# MuJoCo picks its GL backend on first import: headless software EGL unless the user chose one.
settle_backend()

__version__ = "0.1.0"

from cable_mj.registration import register_envs  # noqa: E402

register_envs()
