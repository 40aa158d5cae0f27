"""Method registry: a method name and team size -> a ready ``DecentralisedPolicy``.

Learned methods live in their own modules, each exposing ``policy_from_file(path, params)``;
they are imported only when asked for, so the evaluator works before (or without) them and a
missing module or shipped file is a one-line error that says how to get one.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

from cable_mj.controller_io import shipped_path
from cable_mj.errors import CableMJError
from cable_mj.params import CableParams
from cable_mj.policy import DecentralisedPolicy, baseline_policy


@dataclasses.dataclass(frozen=True)
class LearnedMethod:
    """Where a learned method's loader lives and what its shipped file is called."""

    module: str
    file_pattern: str  # ``{n}`` is replaced by the team size
    train_hint: str  # the command that trains one
    loader: str = "policy_from_file"  # the module's ``loader(path, params) -> DecentralisedPolicy``

    @property
    def per_team(self) -> bool:
        """False for a controller that serves any team size (one file for all N)."""
        return "{n}" in self.file_pattern

    def shipped_file(self, n_robots: int) -> Path:
        return shipped_path(self.file_pattern.format(n=n_robots))


LEARNED = {
    "gfs": LearnedMethod("cable_mj.fuzzy", "gfs{n}.json", "cable-mj train gfs --robots {n}"),
    "gfs-shared": LearnedMethod("cable_mj.fuzzy", "gfs-shared.json",
                                "cable-mj train gfs --shared --robots 5 --irregular 5 --generations 50 --out controllers/gfs-shared.json",
                                loader="shared_policy_from_file"),
    "qlearn": LearnedMethod("cable_mj.qlearning", "qlearn{n}.json", "cable-mj train qlearn --robots {n}"),
    # The greedy Q-tables the shipped networks were distilled from, so the two can be compared.
    "qlearn-table": LearnedMethod("cable_mj.qlearning", "qlearn{n}.json", "cable-mj train qlearn --robots {n}",
                                  loader="table_policy_from_file"),
}
METHODS = ("baseline", *LEARNED)


def load_policy(method: str, params: CableParams, path: str | Path | None = None) -> DecentralisedPolicy:
    """The team policy of ``method`` for ``params.n_robots`` robots, from ``path`` or the shipped file."""
    if method == "baseline":
        if path is not None:
            raise CableMJError("the baseline is hand-written and takes no controller file")
        return baseline_policy(params)
    if method not in LEARNED:
        raise CableMJError(f"unknown method {method!r}; expected one of {METHODS}")
    spec, n = LEARNED[method], params.n_robots
    if path is None:
        path = spec.shipped_file(n)
        if not path.exists():
            team = f" for {n} robots" if spec.per_team else ""
            raise CableMJError(f"method {method!r} has no shipped controller{team} "
                               f"(controllers/{path.name} missing); train one with `{spec.train_hint.format(n=n)}`")
    elif not Path(path).exists():
        raise CableMJError(f"controller file not found: {path}")
    policy = _loader(method, spec)(Path(path), params)
    if policy.n_robots != n:
        raise CableMJError(f"{path} gives a policy for {policy.n_robots} robots, not {n}")
    return policy


def _loader(method: str, spec: LearnedMethod):
    """The method's loader (``policy_from_file`` unless the entry names another); a missing
    module is a user-facing error, but an ImportError from inside an existing module is a real
    bug and propagates."""
    try:
        module = importlib.import_module(spec.module)
    except ModuleNotFoundError as err:
        if err.name != spec.module:
            raise
        raise CableMJError(f"method {method!r} is not available in this build (module {spec.module} missing)") from None
    loader = getattr(module, spec.loader, None)
    if loader is None:
        raise CableMJError(f"method {method!r}: {spec.module} has no {spec.loader}()")
    return loader
