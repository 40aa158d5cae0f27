"""A sweep run's folder as data the report can trust: what each run writes, and how the report
reads it back without believing what it has not checked.

A run writes ``controller.json``, ``episodes.json``, ``curve.json`` and ``config.json``, then
``metrics.json`` last, which carries the SHA-256 of the other four and of its own content, and names the run
(its spec). The report takes a run only when every file parses, the spec is one the sweep can
make (a method, task, team size and seed of the registry) and matches both the folder it sits
in and ``config.json``, every number is of its kind and range, and the digests match. A run
that fails any check is left out, with the reason. The digest is unkeyed: it catches damaged,
edited or copied-in files, not a forger who recomputes it (that needs a key the workers share).

Text from a run folder reaches the report only through :func:`safe_text`, so a folder name
cannot write markup into ``sweep.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from pathlib import Path

from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import COMMIT_PATTERN
from cable_mj.io.outputs import OutputFile
from cable_mj.io.readers import read_json

#: The files a finished run's metrics vouch for, written before ``metrics.json``.
RUN_FILES = ("controller.json", "episodes.json", "curve.json", "config.json")
#: What every test episode row holds besides its target (:func:`cable_mj.envs.rollout.episode_rows`):
#: flags, and numbers that may be None (NaN in the run).
EPISODE_FLAGS = ("success", "arrived", "broken")
EPISODE_NUMBERS = ("arrival_s", "cost", "sse_m", "settling_s", "energy_j", "mean_abs_dv_v", "ripple_v")
#: Highest seed a sweep runs (``--seeds`` at most this + 1).
MAX_SEED = 9999


class DamagedRun(Exception):
    """A run folder the report cannot use; the message says what is wrong."""


@dataclasses.dataclass(frozen=True)
class RunSpec:
    method: str
    n_robots: int
    task: str
    seed: int

    def folder(self, out: Path) -> Path:
        return Path(out) / self.method / f"n{self.n_robots}" / self.task / f"seed{self.seed}"

    @property
    def label(self) -> str:
        return f"{self.method} N={self.n_robots} {self.task} seed {self.seed}"


def safe_text(text: str) -> str:
    """``text`` with anything but letters, digits, spaces and plain punctuation replaced by ``?``
    (no markup, pipes, backticks or control characters)."""
    return re.sub(r"[^A-Za-z0-9 _.,:;()/=+%'-]", "?", str(text))[:300]


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _body_digest(metrics: dict) -> str:
    return _sha256(json.dumps({k: v for k, v in metrics.items() if k != "digest"}, sort_keys=True).encode())


def write_metrics(folder: Path, metrics: dict) -> dict:
    """``metrics`` with the digests of the run's files and of itself, written as ``metrics.json``."""
    files = {name: _sha256((folder / name).read_bytes()) for name in RUN_FILES}
    metrics = json.loads(json.dumps({**metrics, "files": files}))  # the digest is of what a reader parses
    metrics["digest"] = _body_digest(metrics)
    OutputFile(folder / "metrics.json", "run metrics").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics


def _require(ok: bool, what: str) -> None:
    if not ok:
        raise DamagedRun(what)


def _whole(value, low: int, high: float = math.inf) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def _real(value, low: float = 0.0, high: float = math.inf, optional: bool = False) -> bool:
    if value is None:
        return optional
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and low <= value <= high
    )


def check_spec(doc, methods: tuple[str, ...]) -> RunSpec:
    """The spec a run file names, if it is one the sweep can make."""
    from cable_mj.envs.tasks import TASKS
    from cable_mj.physics.params import MAX_ROBOTS

    _require(isinstance(doc, dict) and set(doc) == {"method", "n_robots", "task", "seed"}, "its spec is malformed")
    _require(doc["method"] in methods, "its spec names an unknown method")
    _require(doc["task"] in TASKS, "its spec names an unknown task")
    _require(_whole(doc["n_robots"], 3, MAX_ROBOTS), "its spec has an impossible team size")
    _require(_whole(doc["seed"], 0, MAX_SEED), "its spec has an impossible seed")
    return RunSpec(**doc)


def _read(folder: Path, name: str):
    try:
        return read_json(folder / name, name)
    except CableMJError as err:
        raise DamagedRun(str(err).replace(str(folder / name), name)) from None


def _episode_row(row) -> bool:
    return (
        isinstance(row, dict)
        and isinstance(row.get("target"), list)
        and len(row["target"]) == 2
        and all(_real(v, -math.inf) for v in row["target"])
        and all(isinstance(row.get(f), bool) for f in EPISODE_FLAGS)
        and all(_real(row.get(f, math.nan), -math.inf, optional=True) for f in EPISODE_NUMBERS)
    )


def load_run(folder: Path, out: Path, methods: tuple[str, ...], budgets: tuple[str, ...]) -> dict:
    """The verified metrics of the run in ``folder``, with its ``config``, ``curve`` and test
    ``episodes``, or :class:`DamagedRun` saying what is wrong."""
    metrics = _read(folder, "metrics.json")
    _require(isinstance(metrics, dict), "metrics.json is not an object")
    spec = check_spec(metrics.get("spec"), methods)
    _require(spec.folder(out) == folder, "metrics.json names another run than its folder")
    _require(
        isinstance(metrics.get("files"), dict) and isinstance(metrics.get("digest"), str),
        "metrics.json carries no digest (not written by a sweep)",
    )
    _require(metrics["digest"] == _body_digest(metrics), "metrics.json does not match its digest (edited)")
    for name in RUN_FILES:
        try:
            data = (folder / name).read_bytes()
        except OSError as err:
            raise DamagedRun(f"{name} cannot be read ({err.strerror or err})") from None
        _require(metrics["files"].get(name) == _sha256(data), f"{name} does not match the digest in metrics.json")
    config, curve, episodes = _read(folder, "config.json"), _read(folder, "curve.json"), _read(folder, "episodes.json")
    _require(isinstance(config, dict) and config.get("spec") == metrics["spec"], "config.json names another run")
    _require(config.get("budget") in budgets, "config.json names an unknown budget")
    _require(
        isinstance(config.get("commit"), str) and bool(re.fullmatch(COMMIT_PATTERN, config["commit"])),
        "config.json names no commit",
    )
    test = metrics.get("test")
    _require(
        isinstance(test, dict) and _whole(test.get("n"), 1) and _whole(test.get("successes"), 0, test["n"]),
        "its test counts are missing or impossible",
    )
    _require(
        _real(test.get("mean_arrival_s"), optional=True) and _real(test.get("mean_cost"), optional=True),
        "its mean arrival time or cost is not a number",
    )
    _require(
        isinstance(episodes, list)
        and len(episodes) == test["n"]
        and all(map(_episode_row, episodes))
        and sum(row["success"] for row in episodes) == test["successes"],
        "episodes.json does not hold the test episodes its metrics count",
    )
    _require(
        _real(metrics.get("env_steps")) and _real(metrics.get("wall_s")) and _real(metrics.get("cpu_s"), optional=True),
        "its training cost is missing or not a number",
    )
    _require(
        isinstance(curve, list)
        and all(
            isinstance(p, dict)
            and _real(p.get("env_steps"))
            and _real(p.get("wall_s"), optional=True)
            and _real(p.get("success"), 0.0, 1.0)
            for p in curve
        ),
        "curve.json is not a learning curve",
    )
    return {**metrics, "config": config, "curve": curve, "episodes": episodes}
