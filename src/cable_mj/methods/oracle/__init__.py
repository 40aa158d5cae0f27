"""``oracle``: the centralised planner (:mod:`cable_mj.methods.oracle.planner`), the one declared
exception to decentralisation: it reads every episode's true state and physics, and bounds what
decentralised control can reach."""

from __future__ import annotations

from cable_mj.methods import CENTRALISED, Method, from_params

METHOD = Method(
    "oracle",
    from_params("cable_mj.methods.oracle.planner:oracle_policy"),
    label="oracle (centralised)",
    kind=CENTRALISED,
    summary="centralised time-optimal planner on the true state and each episode's physics",
)
