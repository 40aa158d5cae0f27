"""Genetic fuzzy systems: batched Mamdani inference (:mod:`~cable_mj.methods.gfs.fuzzy`) tuned by
a GA on the twin (:mod:`~cable_mj.methods.gfs.ga`, its settings :mod:`~cable_mj.methods.gfs.config`).

Three methods: ``knowledge-seed``, the rule base every GA run starts from (generation 0,
no file); ``gfs``, one system per robot (world-frame inputs, files per team size); and
``gfs-shared``, one robot-frame system every robot of any team runs."""

from __future__ import annotations

from cable_mj.methods import Method, from_file, from_params

TRAINER = "cable_mj.methods.gfs.config:TRAINER"


METHODS = (
    Method(
        "knowledge-seed",
        from_params("cable_mj.methods.gfs.ga:knowledge_seed_policy"),
        label="knowledge seed (GA generation 0)",
        summary="the GA's knowledge-seeded fuzzy rule base, untrained",
    ),
    Method(
        "gfs",
        from_file("cable_mj.methods.gfs.fuzzy:policy_from_file"),
        label="GFS (one per robot)",
        stem="gfs{n}",
        trainer=TRAINER,
        train_hint="cable-mj train gfs --robots {n}",
        summary="one genetic fuzzy system per robot (paper §4.1), GA-tuned on the twin",
    ),
    Method(
        "gfs-shared",
        from_file("cable_mj.methods.gfs.fuzzy:shared_policy_from_file"),
        label="GFS shared (any N)",
        stem="gfs-shared",
        trainer=TRAINER,
        train_settings=(("shared", True),),
        tracking=True,
        train_hint="cable-mj train gfs --shared --robots 5 --irregular 5 --generations 50 "
        "--out controllers/gfs-shared.json",
        summary="one robot-frame fuzzy system shared by every robot of any team",
    ),
)
