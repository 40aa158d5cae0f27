"""``student``: one network for every robot, on its own memory (a window of its ``proprio``
observations and commands, a clock and a fit of its own motor:
:mod:`~cable_mj.methods.memory`), trained to imitate the oracle on the batched twin
(:mod:`~cable_mj.methods.student.imitation`, its settings :mod:`~cable_mj.methods.student.config`).
Trained on reach-random and two team sizes, one file serves every level and any team."""

from __future__ import annotations

from cable_mj.methods import Method, from_file

METHOD = Method(
    "student",
    from_file("cable_mj.methods.student.controller:policy_from_file"),
    label="student (imitates the oracle, own memory)",
    stem="student",
    trainer="cable_mj.methods.student.config:TRAINER",
    train_hint="cable-mj train student",
    summary="a per-robot network on its own observation history, trained to imitate the oracle",
)
