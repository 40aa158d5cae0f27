"""Independent Q-learning (paper §4.2): one tabular learner per robot on the batched twin
(:mod:`~cable_mj.methods.qlearn.learner`, its settings :mod:`~cable_mj.methods.qlearn.config`),
each greedy table distilled into a 4-30-1 network. ``qlearn`` runs the networks;
``qlearn-table`` the greedy tables kept in the same file, so the two can be compared."""

from __future__ import annotations

from cable_mj.methods import Method, from_file

TRAINER = "cable_mj.methods.qlearn.config:TRAINER"


METHODS = (
    Method(
        "qlearn",
        from_file("cable_mj.methods.qlearn.learner:policy_from_file"),
        label="Q-learning → ANN",
        stem="qlearn{n}",
        trainer=TRAINER,
        tracking=True,
        train_hint="cable-mj train qlearn --robots {n}",
        summary="independent Q-learners, each table distilled into a small network",
    ),
    Method(
        "qlearn-table",
        from_file("cable_mj.methods.qlearn.learner:table_policy_from_file"),
        label="Q-tables (greedy)",
        stem="qlearn{n}",
        ladder=False,
        train_hint="cable-mj train qlearn --robots {n}",
        summary="the greedy Q-tables a qlearn file's networks were distilled from",
    ),
)
