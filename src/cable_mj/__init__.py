"""cable_mj: N fixed robots steer one object through elastic cables, without talking.

MuJoCo models, an analytic twin, a dm_control-style suite and learned decentralised
controllers (genetic fuzzy and Q-learning) after Sathyan, Cohen & Ma (IJAIA 2019).
"""

__version__ = "0.1.0"
