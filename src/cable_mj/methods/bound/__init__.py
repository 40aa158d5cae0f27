"""``bound`` and ``bound-adaptive``: the decentralised bounds. Every robot, on its own, runs the
oracle's planner and control law on a twin of the whole team that it simulates in its head, from
what every robot knows before it moves (layout, target, delay) and nothing any other robot sees:
``bound`` is also briefed on each episode's physics (:mod:`cable_mj.methods.bound.mind`: what
decentralisation alone costs), ``bound-adaptive`` measures its own motor with its own encoder
and current sensor and assumes the rest (:mod:`cable_mj.methods.bound.adaptive`)."""

from __future__ import annotations

from cable_mj.methods import Method, from_params

METHODS = (
    Method(
        "bound",
        from_params("cable_mj.methods.bound.mind:bound_policy"),
        label="bound (decentralised, known physics)",
        reference=True,
        summary="each robot alone simulates the team under the known physics and runs the oracle's law in its head",
    ),
    Method(
        "bound-adaptive",
        from_params("cable_mj.methods.bound.adaptive:adaptive_policy"),
        label="bound (decentralised, own motor measured)",
        reference=True,
        summary="the bound with the physics unknown: each robot measures its motor from its own reel and current",
    ),
)
