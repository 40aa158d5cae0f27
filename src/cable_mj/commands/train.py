"""``cable-mj train NAME``: one command per trainer of the method registry
(:class:`cable_mj.methods.training.Trainer`: ``gfs``, ``qlearn``, ``ppo``, and any plugin's).
Every setting of a run is an option, generated from the trainer's config dataclass (as CleanRL
does with its ``Args``), with the team's defaults from the trainer.

Outputs are checked and locked before the run starts: by default they go under ``runs/``, so
training never touches the shipped controllers unless ``--out`` names them. A checkpoint is
written every few generations/batches/updates; ``--resume`` continues it, and also finishes a
run whose controller could not be written at the end.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from cable_mj import methods
from cable_mj.commands.options import (
    add_config_options,
    add_set_option,
    config_settings,
    params_from_args,
    parse_settings,
    set_numba_threads,
)
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import task_file_name
from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.methods.training import Trainer
from cable_mj.reports.parts import command_line

THREADS_HELP = (
    "numba threads (default 1: a rollout is ~10^4 short parallel regions, and on a shared machine each "
    "waits for a descheduled thread, 10-20x slower; run trainings side by side)"
)


def trainers() -> dict[str, Trainer]:
    """Every distinct trainer of the registry by name, in its order (``gfs`` and ``gfs-shared``
    share one). Naming them imports only the config modules."""
    found: dict[str, Trainer] = {}
    for method in methods.registry().values():
        if method.trainer is not None:
            trainer = method.training()
            found.setdefault(trainer.name, trainer)
    return found


def register(sub) -> None:
    p = sub.add_parser("train", help="train a learned controller")
    commands = p.add_subparsers(dest="trainer", required=True, metavar="METHOD")
    for name, trainer in trainers().items():
        q = commands.add_parser(name, help=trainer.help)
        if "robots" not in {f.name for f in dataclasses.fields(trainer.config_class)}:
            q.add_argument("--robots", type=int, default=3, help="team size N (default: 3)")
        add_config_options(q, trainer.config_class, trainer.config({}, {}), skip=trainer.skip)
        q.add_argument(
            "--out",
            type=Path,
            default=None,
            help="controller file (default: runs/<the method's file name>, e.g. runs/gfs3.json)",
        )
        q.add_argument(
            "--checkpoint", type=Path, default=None, help="checkpoint file (default: OUT with suffix .ckpt.npz)"
        )
        q.add_argument("--resume", action="store_true", help="continue from the checkpoint")
        q.add_argument("--threads", type=int, default=1, help=THREADS_HELP)
        add_set_option(q)
        q.set_defaults(func=run, training=trainer)


def run(args) -> int:
    """Settings and paths are checked before numba or torch is imported (a bad one fails in well
    under a second)."""
    trainer = args.training
    settings = config_settings(trainer.config_class, args)
    if "robots" not in settings and hasattr(args, "robots"):
        settings["robots"] = args.robots
    physics = parse_settings(args.set)
    cfg = trainer.config(settings, physics)
    method = methods.get(trainer.method(cfg))
    robots = settings.get("robots", 3)
    first = robots if isinstance(robots, int) else robots[0]
    params = params_from_args(first, args.set, cfg.task)
    out = OutputFile(
        args.out
        if args.out is not None
        else Path("runs") / task_file_name((method.stem or method.name).format(n=first), cfg.task),
        "controller file",
        suffix=".json",
    )
    checkpoint = OutputFile(
        args.checkpoint if args.checkpoint is not None else out.path.with_suffix(".ckpt.npz"), "checkpoint"
    )
    set_numba_threads(args.threads)  # numba takes a second to import: after the settings and paths
    with claim(out, checkpoint):
        result = trainer.train(
            cfg,
            params,
            checkpoint=checkpoint,
            resume=args.resume,
            progress=True,
            command=command_line(args.argv) if getattr(args, "argv", None) else None,
        )
        print(result.summary)
        try:  # if the controller cannot be written, the finished run is still in the final checkpoint
            result.write(out)
        except CableMJError as err:
            if checkpoint.real.exists():
                raise CableMJError(
                    f"{err}; the finished run is in {show(checkpoint.path)}: rerun with --resume to write it"
                ) from None
            raise
    print(f"wrote {show(out.path)}")
    return 0
