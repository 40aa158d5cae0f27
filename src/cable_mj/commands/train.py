"""``cable-mj train gfs|qlearn``: every setting of a run is an option, generated from the
method's config dataclass (:class:`~cable_mj.methods.gfs_config.GAConfig`, :class:`~cable_mj.methods.qlearning_config.QConfig`),
with the team's defaults from its ``for_team``.

Outputs are checked and locked before the run starts: by default they go under ``runs/``, so
training never touches the shipped controllers unless ``--out`` names them. A checkpoint is
written every few generations/batches; ``--resume`` continues it to the result an uninterrupted
run gives, and also finishes a run whose controller could not be written at the end.
"""

from __future__ import annotations

import shlex
from pathlib import Path

from cable_mj.commands.options import (
    add_config_options,
    add_set_option,
    check_threads,
    config_settings,
    params_from_args,
    parse_settings,
)
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import task_file_name
from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.methods.gfs_config import GAConfig
from cable_mj.methods.ppo_config import PPOConfig
from cable_mj.methods.qlearning_config import QConfig

THREADS_HELP = ("numba threads (default 1: a rollout is ~10^4 short parallel regions, and on a shared machine each "
                "waits for a descheduled thread, 10-20x slower; run trainings side by side)")


def register(sub) -> None:
    p = sub.add_parser("train", help="train a learned controller")
    methods = p.add_subparsers(dest="method", required=True, metavar="METHOD")
    g = methods.add_parser("gfs", help="train one genetic fuzzy system per robot, or one shared by all (GA on the twin)")
    add_config_options(g, GAConfig, GAConfig())
    _add_run_options(g, "runs/gfsN.json, runs/gfs-shared.json with --shared; runs/gfsN-TASK.json for another task")
    g.set_defaults(func=run_gfs)
    q = methods.add_parser("qlearn", help="independent Q-learners distilled into networks (paper §4.2)")
    q.add_argument("--robots", type=int, default=3, help="team size N (default: 3)")
    add_config_options(q, QConfig, QConfig.for_team(3))
    _add_run_options(q, "runs/qlearnN.json; runs/qlearnN-TASK.json for another task")
    q.set_defaults(func=run_qlearn)
    r = methods.add_parser("ppo", help="IPPO: one network shared by every robot, trained by PPO on the batched twin")
    add_config_options(r, PPOConfig, PPOConfig(), skip=("physics",))
    r.add_argument("--out", type=Path, default=None,
                   help="controller file (default: runs/ppoN.json, runs/ppo-shared.json for several team sizes)")
    r.add_argument("--checkpoint", type=Path, default=None, help="checkpoint file (default: OUT with suffix .ckpt.npz)")
    r.add_argument("--resume", action="store_true", help="continue from the checkpoint (with fresh episodes)")
    r.add_argument("--threads", type=int, default=1, help=THREADS_HELP)
    add_set_option(r)
    r.set_defaults(func=run_ppo)


def _add_run_options(p, default_out: str) -> None:
    p.add_argument("--out", type=Path, default=None, help=f"controller file (default: {default_out})")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint file (default: OUT with suffix .ckpt.npz)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument("--threads", type=int, default=1, help=THREADS_HELP)
    add_set_option(p)


def _outputs(args, stem: str, task: str) -> tuple[OutputFile, OutputFile]:
    out = OutputFile(args.out if args.out is not None else Path("runs") / task_file_name(stem, task),
                     "controller file", suffix=".json")
    checkpoint = OutputFile(args.checkpoint if args.checkpoint is not None else out.path.with_suffix(".ckpt.npz"),
                            "checkpoint")
    return out, checkpoint


def _command(args) -> str:
    """The command line that ran this training (recorded in the controller's metadata)."""
    return shlex.join(["cable-mj", *args.argv]) if getattr(args, "argv", None) is not None else None


def _publish(save, out: OutputFile, checkpoint: OutputFile) -> None:
    """Write the controller; if that fails the training is still in the final checkpoint."""
    try:
        save()
    except CableMJError as err:
        if checkpoint.real.exists():
            raise CableMJError(f"{err}; the finished run is in {show(checkpoint.path)}: rerun with --resume to "
                               "write it") from None
        raise
    print(f"wrote {show(out.path)}")


def _set_threads(threads: int) -> None:
    """numba's threads, once the settings and paths are checked (numba takes a second to import)."""
    import numba

    numba.set_num_threads(check_threads(threads))


def run_gfs(args) -> int:
    cfg = GAConfig.for_team(**{"robots": 3, **config_settings(GAConfig, args)})
    params = params_from_args(cfg.robots, args.set, cfg.task)
    out, checkpoint = _outputs(args, "gfs-shared" if cfg.shared else f"gfs{cfg.robots}", cfg.task)
    _set_threads(args.threads)
    from cable_mj.methods import gfs

    with claim(out, checkpoint):
        genes, _, meta = gfs.train(cfg, checkpoint, args.resume, params=params)
        meta["command"] = _command(args)
        result, seed = meta["result"], meta["result"]["seed"]
        print(f"{cfg.kind} N={cfg.robots} {cfg.task}: generation {result['picked_generation']}, validation "
              f"{result['validation_successes']} held, mean arrival {result['validation_arrival_s']} s, objective "
              f"{result['validation_objective']} (knowledge seed: {seed['validation_successes']}, "
              f"{seed['validation_arrival_s']} s, {seed['validation_objective']}), {meta['training_wall_s']:.0f} s")
        _publish(lambda: gfs.save_team(out, genes, meta, cfg.frame, cfg.kind), out, checkpoint)
    return 0


def run_qlearn(args) -> int:
    cfg = QConfig.for_team(args.robots, **config_settings(QConfig, args))
    params = params_from_args(args.robots, args.set, cfg.task)
    out, checkpoint = _outputs(args, f"qlearn{params.n_robots}", cfg.task)
    _set_threads(args.threads)
    from cable_mj.methods import qlearning

    with claim(out, checkpoint):
        tables = qlearning.train(params, cfg, checkpoint=checkpoint, resume=args.resume)
        weights, reports = qlearning.distil(cfg, params, tables)
        print(f"qlearn N={params.n_robots}: {tables.episode} episodes, {tables.wall_s:.0f} s training, "
              f"dataset sizes {[r['samples'] for r in reports]}")
        _publish(lambda: qlearning.save_run(out, cfg, params, tables, weights, reports, command=_command(args)),
                 out, checkpoint)
    return 0


def run_ppo(args) -> int:
    """Settings and paths are checked before torch is imported (a bad one fails in well under a second)."""
    settings = config_settings(PPOConfig, args)
    cfg = PPOConfig(**settings, physics=tuple(parse_settings(args.set).items()))
    name = f"ppo{cfg.robots[0]}.json" if len(cfg.robots) == 1 else "ppo-shared.json"
    out = OutputFile(args.out if args.out is not None else Path("runs") / name, "controller file", suffix=".json")
    checkpoint = OutputFile(args.checkpoint if args.checkpoint is not None else out.path.with_suffix(".ckpt.npz"),
                            "checkpoint")
    _set_threads(args.threads)
    from cable_mj.methods import ppo

    with claim(out, checkpoint):
        run, _ = ppo.train(cfg, checkpoint=checkpoint.path, resume=args.resume)
        best = run.best["validation"]
        print(f"ppo N={','.join(map(str, cfg.robots))}: validation {best['successes']}/{best['of']} at update "
              f"{run.best['update']}; {run.env_steps} env-steps, {run.wall_s:.0f} s wall, {run.cpu_s:.0f} s CPU")
        _publish(lambda: ppo.save_run(out, cfg, run, _command(args)), out, checkpoint)
    return 0
