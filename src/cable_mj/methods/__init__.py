"""Method registry: a method name, team size and task -> a ready team policy.

The hand-written methods take no file: ``baseline`` (the distance servo), ``seed`` (the GA's
knowledge-seeded fuzzy system, :func:`cable_mj.methods.gfs.knowledge_seed`, that every GA run starts
from) and ``oracle`` (centralised, :mod:`cable_mj.methods.oracle`; the one policy that reads the whole
environment). Each learned method names its loader (``loader(path, params) -> policy``) and
its shipped files: ``<stem>.json`` trained on ``reach`` (``gfs5.json``), ``<stem>-<task>.json``
trained on another task (``gfs5-reach-heavy.json``, ``gfs-shared-reach-random.json``).

For a level of the ladder, :func:`controller_for` picks the first shipped file of: trained on
that level, on ``reach-random`` (the domain-randomised controller, meant for every level), on
``reach`` (the paper's operating point: only its own controllers serve it); it
says which, so a report can mark a controller scored on a task it was not trained on. A
missing file is a one-line error that says how to train one. A learned method registered here
(``ladder=True``) is a row of the ladder and the study without further changes.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from pathlib import Path

from cable_mj.envs.policy import DecentralisedPolicy, baseline_policy
from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import shipped_path, task_file_name
from cable_mj.io.outputs import show
from cable_mj.physics.params import CableParams


@dataclasses.dataclass(frozen=True)
class LearnedMethod:
    """How a learned method's files load and what its shipped files are called."""

    loader: Callable[[Path, CableParams], DecentralisedPolicy]
    stem: str  # file name stem; ``{n}`` is replaced by the team size
    train_hint: str  # the command that trains one for reach
    #: A row of the ladder (False for a second view of another method's file).
    ladder: bool = True

    @property
    def per_team(self) -> bool:
        """False for a controller that serves any team size (one file for all N)."""
        return "{n}" in self.stem

    def shipped_file(self, n_robots: int, task: str = "reach") -> Path:
        return shipped_path(task_file_name(self.stem.format(n=n_robots), task))

    def hint(self, n_robots: int, task: str) -> str:
        return self.train_hint.format(n=n_robots) + ("" if task == "reach" else f" --task {task}")


def _loader(module: str, name: str) -> Callable[[Path, CableParams], DecentralisedPolicy]:
    """A method's file loader, its module imported when a file is loaded (fuzzy and Q-learning
    compile numba kernels on import, PPO loads torch): naming the methods stays instant."""
    def load(path: Path, params: CableParams) -> DecentralisedPolicy:
        return getattr(importlib.import_module(f"cable_mj.methods.{module}"), name)(path, params)
    return load


LEARNED = {
    "gfs": LearnedMethod(_loader("fuzzy", "policy_from_file"), "gfs{n}", "cable-mj train gfs --robots {n}"),
    "gfs-shared": LearnedMethod(_loader("fuzzy", "shared_policy_from_file"), "gfs-shared",
                                "cable-mj train gfs --shared --robots 5 --irregular 5 --generations 50 "
                                "--out controllers/gfs-shared.json"),
    "qlearn": LearnedMethod(_loader("qlearning", "policy_from_file"), "qlearn{n}", "cable-mj train qlearn --robots {n}"),
    "ppo": LearnedMethod(_loader("ppo", "policy_from_file"), "ppo{n}", "cable-mj train ppo --robots {n}"),
    "ppo-shared": LearnedMethod(_loader("ppo", "policy_from_file"), "ppo-shared",
                                "cable-mj train ppo --robots 3 5 8 --num-envs 128 --out controllers/ppo-shared.json"),
    # The greedy Q-tables the shipped networks were distilled from, so the two can be compared.
    "qlearn-table": LearnedMethod(_loader("qlearning", "table_policy_from_file"), "qlearn{n}", "cable-mj train qlearn --robots {n}",
                                  ladder=False),
}
#: Methods without a controller file.
HAND_WRITTEN = ("baseline", "seed")
METHODS = (*HAND_WRITTEN, *LEARNED, "oracle")


def fallback_tasks(task: str) -> tuple[str, ...]:
    """The tasks whose controllers serve ``task``, best first: itself, then for a level of the
    ladder reach-random and reach (``reach`` is served by reach controllers only)."""
    return ("reach",) if task == "reach" else tuple(dict.fromkeys((task, "reach-random", "reach")))


def controller_for(method: str, n_robots: int, task: str = "reach") -> tuple[Path, str]:
    """The shipped file ``method`` runs on ``task`` for ``n_robots`` robots and the task it was
    trained on (see the module docstring), or a one-line error that says how to train one."""
    get_task(task)
    spec = LEARNED[method]
    for trained_on in fallback_tasks(task):
        path = spec.shipped_file(n_robots, trained_on)
        if path.exists():
            return path, trained_on
    team = f" for {n_robots} robots" if spec.per_team else ""
    names = ", ".join(spec.shipped_file(n_robots, t).name for t in fallback_tasks(task))
    raise CableMJError(f"method {method!r} has no shipped controller{team} (controllers/{names} missing); "
                       f"train one with `{spec.hint(n_robots, task)}`")


def load_policy(method: str, params: CableParams, path: str | Path | None = None, task: str = "reach"):
    """The team policy of ``method`` for ``params.n_robots`` robots, from ``path`` or the shipped
    file for ``task`` (:func:`controller_for`)."""
    if method not in METHODS:
        raise CableMJError(f"unknown method {method!r}; expected one of {METHODS}")
    if method in HAND_WRITTEN or method == "oracle":
        if path is not None:
            raise CableMJError(f"the {method} is {'centralised' if method == 'oracle' else 'hand-written'} "
                               "and takes no controller file")
        return _built_in(method, params)
    n = params.n_robots
    if path is None:
        path, _ = controller_for(method, n, task)
    elif not Path(path).exists():
        raise CableMJError(f"controller file not found: {show(path)}")
    policy = LEARNED[method].loader(Path(path), params)
    if policy.n_robots != n:
        raise CableMJError(f"{show(path)} gives a policy for {policy.n_robots} robots, not {n}")
    return policy


def _built_in(method: str, params: CableParams):
    if method == "baseline":
        return baseline_policy(params)
    if method == "seed":
        from cable_mj.methods import fuzzy
        from cable_mj.methods.gfs import knowledge_seed

        return fuzzy.team_policy(knowledge_seed(params)[None], params, "world", name="seed")
    from cable_mj.methods.oracle import oracle_policy

    return oracle_policy(params)
