"""What a training run leaves besides its controller: checkpoints, and the metadata schema.

Both trainers (:mod:`cable_mj.methods.gfs.ga`, :mod:`cable_mj.methods.qlearn.learner`) checkpoint through
:func:`save_checkpoint` / :func:`load_checkpoint` (one ``.npz``: the run's arrays and one JSON
record of its configuration and progress, written atomically) and describe a finished run with
:func:`training_metadata`, so a controller file says the same things in the same places
whichever method made it.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import as_output, path_of, show
from cable_mj.io.readers import read_npz
from cable_mj.physics.params import MAX_ROBOTS, CableParams

METADATA_SCHEMA = "cable_mj.training"


def save_checkpoint(out, config: dict, arrays: dict[str, np.ndarray], progress: dict) -> None:
    """``arrays`` and ``{"config": config, "progress": progress}`` (JSON) in one npz, atomically:
    a run killed mid-write leaves the previous checkpoint."""
    buf = io.BytesIO()
    record = np.array(json.dumps({"config": config, "progress": progress}))
    np.savez_compressed(buf, **{"record": record, **arrays})  # type: ignore[arg-type]  # (numpy's stub types **kwds as allow_pickle)
    as_output(out, "checkpoint").write_bytes(buf.getvalue())


def load_checkpoint(path, config: dict, names: tuple[str, ...]) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays ``names`` and the progress record of a checkpoint written with ``config``, or a
    one-line error (missing, unreadable, truncated, or from a run with other settings)."""
    path = path_of(path)
    if path is None:
        raise CableMJError("no checkpoint to resume: give --checkpoint")
    if not path.exists():
        raise CableMJError(f"no checkpoint to resume at {show(path)}")
    data = read_npz(path, "checkpoint", ("record", *names))
    try:
        record = json.loads(str(data.pop("record")))
        saved, progress = record["config"], record["progress"]
    except (ValueError, KeyError, TypeError, RecursionError):
        raise CableMJError(f"checkpoint {show(path)} has no readable run record; not a cable_mj checkpoint") from None
    if saved != config:
        diff = sorted(k for k in set(saved) | set(config) if saved.get(k) != config.get(k))
        raise CableMJError(
            f"checkpoint {show(path)} is from a run with different settings ({', '.join(diff)}); "
            "rerun without --resume or with the same settings"
        )
    return data, progress


def check_array(
    path, name: str, array: np.ndarray, shape: tuple, kind: str = "f", allow_nan: bool = False
) -> np.ndarray:
    """A checkpoint array of the expected shape (-1: any length) and dtype kind ("f", "i"),
    finite (``allow_nan``: NaN allowed, as "none", never infinity)."""
    ok = array.ndim == len(shape) and all(want in (-1, got) for want, got in zip(shape, array.shape))
    if not ok or array.dtype.kind != kind:
        raise CableMJError(
            f"checkpoint {show(path)}: {name} has shape {array.shape} ({array.dtype}), expected {shape} ({kind})"
        )
    if array.dtype.kind == "f" and not np.all(np.isfinite(array) | (allow_nan & np.isnan(array))):
        raise CableMJError(f"checkpoint {show(path)}: {name} holds NaN or infinity")
    return array


def check_network_config(cfg, counts: tuple[str, ...], max_count: int, max_layers: int, max_width: int) -> None:
    """The checks every network trainer's config makes (PPO, the student), as one-line errors:
    ``robots`` team sizes and ``hidden`` layer widths as tuples of whole numbers in range (set
    back on the frozen ``cfg``), the counters ``counts`` in 1..``max_count``, ``seed`` >= 0."""
    for name in ("robots", "hidden"):
        value = getattr(cfg, name)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise CableMJError(f"{name} must be a list of whole numbers, got {value!r}")
        object.__setattr__(cfg, name, tuple(value))
    if not cfg.robots or not all(_whole(n) and 3 <= n <= MAX_ROBOTS for n in cfg.robots):
        raise CableMJError(f"robots must list team sizes >= 3 (at most {MAX_ROBOTS}), got {cfg.robots}")
    if len(cfg.hidden) > max_layers or not all(_whole(n) and 1 <= n <= max_width for n in cfg.hidden):
        raise CableMJError(f"hidden must list at most {max_layers} layer widths in 1..{max_width}, got {cfg.hidden}")
    object.__setattr__(cfg, "robots", tuple(int(n) for n in cfg.robots))
    object.__setattr__(cfg, "hidden", tuple(int(n) for n in cfg.hidden))
    for name in counts:
        value = getattr(cfg, name)
        if not _whole(value) or not 1 <= value <= max_count:
            raise CableMJError(f"{name} must be a whole number in 1..{max_count:.0e}, got {value!r}")
    if not _whole(cfg.seed) or cfg.seed < 0:
        raise CableMJError(f"seed must be a whole number >= 0, got {cfg.seed!r}")


def _whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def params_record(params: CableParams) -> dict:
    """The physical parameters a run used that differ from the defaults (``--set`` overrides),
    plus the team size: enough to rebuild its ``CableParams``."""
    defaults = {f.name: f.default for f in dataclasses.fields(CableParams)}  # not a team: a wide one may not fit 0.5 m
    return {k: v for k, v in params.to_dict().items() if k == "n_robots" or v != defaults[k]}


def learning_curve(x_name: str, x, sizes: dict[str, int], **series) -> dict:
    """A learning curve for the metadata: ``{"x": x_name, x_name: [...], "sizes": {...}, name:
    [...], ...}``, every series as long as ``x`` (NaN -> None: JSON has no NaN). The names say
    what each series is (``train_eqn2``: the mean Eqn 2 cost on the training episodes;
    ``validation_successes``: strict successes on the validation set; ...); ``sizes`` gives the
    episodes behind a count (``{"train": 20, "validation": 50}``), so any curve plots as shares."""

    def num(v):
        v = float(v)
        return None if not np.isfinite(v) else round(v, 6)

    curve = {"x": x_name, x_name: [int(v) for v in x], "sizes": {k: int(v) for k, v in sizes.items()}}
    for name, values in series.items():
        if len(values) != len(x):
            raise ValueError(f"learning curve series {name} has {len(values)} points, {x_name} {len(x)}")
        curve[name] = [num(v) for v in values]
    return curve


def training_metadata(
    method: str,
    config: dict,
    params: CableParams,
    *,
    commit: str,
    train_scenarios: int,
    wall_s: float,
    cpu_s: float | None,
    result: dict,
    curve: dict | None = None,
    task: str = "reach",
) -> dict:
    """The metadata of a finished training run, the same schema for every method: what ran
    (method, task, config, parameters, code; ``command`` is filled in by the command line that
    ran it, None for a library call), what it cost (wall and CPU time, the
    machine's load average), the method's own results and its learning curve."""
    return {
        "schema": METADATA_SCHEMA,
        "method": method,
        "task": task,
        "config": config,
        "params": params_record(params),
        "commit": commit,
        "command": None,
        "backend": "twin",
        "train_scenarios": int(train_scenarios),
        "training_wall_s": round(float(wall_s), 1),
        "training_cpu_s": None if cpu_s is None else round(float(cpu_s), 1),
        "load_average": load_average(),
        "result": result,
        "learning_curve": curve,
    }


def load_average() -> list[float] | None:
    """The machine's 1/5/15-minute load averages at the end of training: how shared the cores
    were (training times on a loaded machine measure the others too)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def training_summary(metadata: dict) -> dict:
    """Training scenarios, wall and CPU time of any controller's metadata, this schema or the
    first one (GFS: config fields at the top level; Q-learning: ``scenarios``)."""
    return {
        "train_scenarios": metadata.get("train_scenarios", metadata.get("scenarios")),
        "train_wall_s": metadata.get("training_wall_s"),
        "train_cpu_s": metadata.get("training_cpu_s"),
    }


def recorded_config(metadata: dict) -> dict:
    """The training config a controller's metadata records: under ``config`` (GA),
    ``hyperparameters`` (Q-learning, PPO), or at the top level (the first GFS schema)."""
    return metadata.get("config") or metadata.get("hyperparameters") or metadata


# -- the trainer protocol ----------------------------------------------------------------------------
@dataclasses.dataclass
class TrainingRun:
    """What every trainer hands back of a finished run, the same for all: the console line, the
    config as JSON, the budget it used and its validation curve (``{"env_steps", "wall_s" (None
    where not recorded), "success" (share of validation episodes)}`` per point); ``write(out)``
    writes the controller file."""

    summary: str
    config: dict
    env_steps: int
    wall_s: float
    cpu_s: float | None
    curve: list[dict]
    commit: str
    write: Callable[[Any], Any]


def validated_run(label: str, cfg, run, picked: str, write: Callable[[Any], Any]) -> TrainingRun:
    """The :class:`TrainingRun` of a run that validates as it goes and keeps its best network (PPO,
    the student): ``run`` has ``best["validation"]``, ``curve`` (points with ``env_steps``,
    ``wall_s``, ``val_successes``, ``val_of``), ``env_steps``, ``wall_s``, ``cpu_s`` and ``commit``;
    ``picked`` names the point kept ("update 40")."""
    best = run.best["validation"]
    curve = [
        {"env_steps": p["env_steps"], "wall_s": p["wall_s"], "success": p["val_successes"] / p["val_of"]}
        for p in run.curve
    ]
    summary = (
        f"{label} N={','.join(map(str, cfg.robots))}: validation {best['successes']}/{best['of']} at {picked}; "
        f"{run.env_steps} env-steps, {run.wall_s:.0f} s wall, {run.cpu_s:.0f} s CPU"
    )
    return TrainingRun(summary, cfg.to_dict(), run.env_steps, run.wall_s, run.cpu_s, curve, run.commit, write)


class Trainer(Protocol):
    """How a method trains: ``cable-mj train NAME`` (one option per field of ``config_class``,
    except ``skip``) and the sweep (``budgets``: the settings of each named budget) both call
    :meth:`config` and :meth:`train`."""

    name: str
    help: str
    config_class: type
    skip: tuple[str, ...]
    budgets: dict[str, dict]

    def config(self, settings: dict, physics: dict) -> Any:
        """The run's config from the given fields (``robots``: the team size, or sizes, default
        3) and the ``--set`` physics, the method's per-team defaults for the rest."""

    def method(self, config) -> str:
        """The registered method whose controller file the run makes."""

    def train(
        self, config, params: CableParams, *, checkpoint, resume: bool, progress: bool, command: str | None
    ) -> TrainingRun:
        """Train (``params``: the physics of the first team size; ``checkpoint`` written as it
        goes, continued with ``resume``)."""
