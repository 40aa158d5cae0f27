"""``baseline``: the hand-written distance servo (:func:`cable_mj.envs.policy.baseline_policy`),
the simplest method in every table: each robot reels in as far as the object is farther from
it than the target, from its own first input alone."""

from __future__ import annotations

from cable_mj.methods import Method, from_params

METHOD = Method(
    "baseline",
    from_params("cable_mj.envs.policy:baseline_policy"),
    label="baseline (hand-written)",
    tracking=True,
    summary="hand-written distance servo: reel in by how much farther the object is than the target",
)
