"""``baseline``: the hand-written distance servo (:func:`cable_mj.envs.policy.baseline_policy`),
the simplest method in every table: each robot reels in as far as the object is farther from
it than the target, from its own first input alone."""

from __future__ import annotations

from cable_mj.methods import Method


def _policy(params, task, path):
    from cable_mj.envs.policy import baseline_policy

    return baseline_policy(params)


METHOD = Method(
    "baseline",
    _policy,
    label="baseline (hand-written)",
    tracking=True,
    summary="hand-written distance servo: reel in by how much farther the object is than the target",
)
