"""Method registry: a method name and team size -> a ready ``DecentralisedPolicy``.

Each learned method names its loader (``loader(path, params) -> DecentralisedPolicy``) and
its shipped file; a missing shipped file is a one-line error that says how to train one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

from cable_mj import fuzzy, qlearning
from cable_mj.controller_io import shipped_path
from cable_mj.errors import CableMJError
from cable_mj.outputs import show
from cable_mj.params import CableParams
from cable_mj.policy import DecentralisedPolicy, baseline_policy


@dataclasses.dataclass(frozen=True)
class LearnedMethod:
    """How a learned method's files load and what its shipped file is called."""

    loader: Callable[[Path, CableParams], DecentralisedPolicy]
    file_pattern: str  # ``{n}`` is replaced by the team size
    train_hint: str  # the command that trains one

    @property
    def per_team(self) -> bool:
        """False for a controller that serves any team size (one file for all N)."""
        return "{n}" in self.file_pattern

    def shipped_file(self, n_robots: int) -> Path:
        return shipped_path(self.file_pattern.format(n=n_robots))


def _ppo_policy(path: Path, params: CableParams) -> DecentralisedPolicy:
    """PPO's loader, imported when asked for (the module loads torch)."""
    from cable_mj.ppo import policy_from_file

    return policy_from_file(path, params)


LEARNED = {
    "gfs": LearnedMethod(fuzzy.policy_from_file, "gfs{n}.json", "cable-mj train gfs --robots {n}"),
    "gfs-shared": LearnedMethod(fuzzy.shared_policy_from_file, "gfs-shared.json",
                                "cable-mj train gfs --shared --robots 5 --irregular 5 --generations 50 "
                                "--out controllers/gfs-shared.json"),
    "qlearn": LearnedMethod(qlearning.policy_from_file, "qlearn{n}.json", "cable-mj train qlearn --robots {n}"),
    "ppo": LearnedMethod(_ppo_policy, "ppo{n}.json", "cable-mj train ppo --robots {n}"),
    "ppo-shared": LearnedMethod(_ppo_policy, "ppo-shared.json",
                                "cable-mj train ppo --robots 3 5 8 --num-envs 128 --out controllers/ppo-shared.json"),
    # The greedy Q-tables the shipped networks were distilled from, so the two can be compared.
    "qlearn-table": LearnedMethod(qlearning.table_policy_from_file, "qlearn{n}.json",
                                  "cable-mj train qlearn --robots {n}"),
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
        raise CableMJError(f"controller file not found: {show(path)}")
    policy = spec.loader(Path(path), params)
    if policy.n_robots != n:
        raise CableMJError(f"{show(path)} gives a policy for {policy.n_robots} robots, not {n}")
    return policy
