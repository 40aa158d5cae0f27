"""``bound``: the decentralised bound (:mod:`cable_mj.methods.bound.mind`). Every robot, on its
own, runs the oracle's planner and control law on a twin of the whole team that it simulates in
its head, from what every robot knows before it moves (layout, each episode's physics, target,
delay) and nothing any other robot sees. It measures what decentralisation alone costs when the
physics is known."""

from __future__ import annotations

from cable_mj.methods import Method, from_params

METHOD = Method(
    "bound",
    from_params("cable_mj.methods.bound.mind:bound_policy"),
    label="bound (decentralised, known physics)",
    reference=True,
    summary="each robot alone simulates the team under the known physics and runs the oracle's law in its head",
)
