"""The method registry: every method is one :class:`Method`, found in one place.

A method is declared by a module (or subpackage) of this package that defines ``METHOD`` or
``METHODS``: the hand rule (:mod:`~cable_mj.methods.baseline`), the genetic fuzzy systems
(:mod:`cable_mj.methods.gfs`: ``knowledge-seed``, ``gfs``, ``gfs-shared``), Q-learning
(:mod:`cable_mj.methods.qlearn`), PPO (:mod:`cable_mj.methods.ppo`), the decentralised bound
(:mod:`cable_mj.methods.bound`) and the centralised oracle (:mod:`cable_mj.methods.oracle`). A user's own package adds methods through the
entry-point group ``cable_mj.methods`` (docs/own-controller.md): the object it names needs a
``name`` and ``policy(params, task)``; kind, label and training are optional. Every command,
the study, the ladder and the sweep read this registry, so a method declared once is a choice
of ``cable-mj evaluate``, a row of the study and, if it trains, a ``cable-mj train`` command and
a ``sweep`` method.

Declaring modules stay light (no numba, torch or MuJoCo at import: listing the methods is
instant); a method's policy and trainer are named as ``"module:attribute"`` and imported when
used. A learned method's controller files are ``controllers/<stem>.json`` trained on ``reach``
and ``<stem>-<task>.json`` on another task; :func:`controller_for` picks, for a level of the
ladder, the file trained on that level, else on ``reach-random`` (meant for every level), else
on ``reach``, and says which.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import pkgutil
import warnings
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from cable_mj.envs.tasks import get_task
from cable_mj.errors import CableMJError

__all__ = [
    "CENTRALISED",
    "DECENTRALISED",
    "Method",
    "controller_for",
    "get",
    "load_policy",
    "names",
    "registry",
    "resolve",
]
from cable_mj.io.controller_files import shipped_path, task_file_name
from cable_mj.io.outputs import show
from cable_mj.physics.params import CableParams

DECENTRALISED, CENTRALISED = "decentralised", "centralised"
KINDS = (DECENTRALISED, CENTRALISED)
#: The entry-point group through which other packages register methods.
ENTRY_POINT_GROUP = "cable_mj.methods"


def resolve(ref: str | Callable | Any) -> Any:
    """``"package.module:attribute"`` imported now; anything else as it is."""
    if not isinstance(ref, str):
        return ref
    module, _, attribute = ref.partition(":")
    return getattr(importlib.import_module(module), attribute)


def from_file(loader: str) -> Callable:
    """A :attr:`Method.policy` reading the controller file with ``loader(path, params)``
    (``"module:function"``), imported at the first load: the learners compile numba kernels or
    load torch, and naming the methods stays instant."""

    def policy(params, task, path):
        return resolve(loader)(path, params)

    return policy


def from_params(builder: str) -> Callable:
    """A :attr:`Method.policy` for a method without files: ``builder(params)``, imported when used."""

    def policy(params, task, path):
        return resolve(builder)(params)

    return policy


@dataclasses.dataclass(frozen=True)
class Method:
    """One method: what it is called, what it may see, how a policy is made and how it trains.

    ``policy(params, task, path)`` returns the team policy for ``params.n_robots`` robots on
    ``task``, from the controller file ``path`` (None: the shipped one, or none for a method
    without files). ``stem`` names the shipped controller files (``{n}``: the team size; None:
    the method takes no file). ``trainer`` names a :class:`cable_mj.methods.training.Trainer`;
    ``train_settings`` are the config fields that make its run this method (``gfs-shared``:
    ``shared=True``)."""

    name: str
    policy: str | Callable
    label: str = ""
    kind: str = DECENTRALISED
    summary: str = ""
    stem: str | None = None
    trainer: str | None = None
    train_settings: tuple[tuple[str, Any], ...] = ()
    train_hint: str = ""
    #: A row of the ladder and the study's comparison (False: a second view of another's files).
    ladder: bool = True
    #: A row of the moving-target comparison (follows any target, at any team size it ships for).
    tracking: bool = False
    #: A reference row, not a controller to deploy (the decentralised bound): scored beside the
    #: oracle in the comparison and the ladder, kept out of mixed teams and the fault card.
    reference: bool = False
    #: The distribution that registered it through the entry point (None: built in).
    plugin: str | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "@" in self.name or " " in self.name:
            raise CableMJError(f"a method's name must be a non-empty word without '@', got {self.name!r}")
        if self.kind not in KINDS:
            raise CableMJError(f"method {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")

    @property
    def title(self) -> str:
        """The name in tables: the label, else the name."""
        return self.label or self.name

    @property
    def takes_file(self) -> bool:
        return self.stem is not None

    @property
    def per_team(self) -> bool:
        """False for a controller that serves any team size (one file for all N)."""
        return self.stem is not None and "{n}" in self.stem

    def shipped_file(self, n_robots: int, task: str = "reach") -> Path:
        if self.stem is None:
            raise CableMJError(f"method {self.name!r} takes no controller file")
        return shipped_path(task_file_name(self.stem.format(n=n_robots), task))

    def make_policy(self, params: CableParams, task: str = "reach", path: Path | None = None):
        return resolve(self.policy)(params, task, path)

    def training(self):
        """The method's trainer, or a one-line error for a method that does not train."""
        if self.trainer is None:
            raise CableMJError(f"method {self.name!r} does not train")
        return resolve(self.trainer)


def _builtin() -> list[Method]:
    found = []
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        found += [module.METHOD] if hasattr(module, "METHOD") else list(getattr(module, "METHODS", ()))
    return found


def as_method(obj, plugin: str | None = None) -> Method:
    """A registered object as a :class:`Method`: a Method is kept; any object with a ``name`` and
    ``policy(params, task)`` (the plugin minimum) is wrapped, its optional ``label``, ``kind``
    and ``summary`` read."""
    if isinstance(obj, Method):
        return dataclasses.replace(obj, plugin=plugin)
    if not callable(getattr(obj, "policy", None)) or not isinstance(getattr(obj, "name", None), str):
        raise CableMJError(f"{obj!r} is not a method: it needs a name and policy(params, task)")

    def policy(params, task, path):
        if path is not None:
            raise CableMJError(f"method {obj.name!r} takes no controller file")
        return obj.policy(params, task)

    return Method(
        obj.name,
        policy,
        label=getattr(obj, "label", ""),
        kind=getattr(obj, "kind", DECENTRALISED),
        summary=getattr(obj, "summary", "") or (obj.__doc__ or "").strip().split("\n")[0],
        plugin=plugin,
    )


def _plugins(taken: set[str]) -> list[Method]:
    found = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        where = ep.dist.name if ep.dist is not None else ep.value
        try:
            method = as_method(ep.load(), where)
        except Exception as err:  # a broken plugin must not take the built-in methods down with it
            warnings.warn(f"cable_mj: method plugin {ep.name!r} ({where}) not loaded: {err}", stacklevel=2)
            continue
        if method.name in taken:
            warnings.warn(
                f"cable_mj: method plugin {ep.name!r} ({where}) not loaded: the name {method.name!r} is taken",
                stacklevel=2,
            )
            continue
        taken.add(method.name)
        found.append(method)
    return found


@functools.cache
def registry() -> dict[str, Method]:
    """Every method by name: the built-in ones, then the plugins (read once per process)."""
    # hand-written first, then the learned ones, the references, the centralised last (the tables' order)
    methods = {m.name: m for m in sorted(_builtin(), key=lambda m: (m.kind == CENTRALISED, m.reference, m.takes_file))}
    methods.update((m.name, m) for m in _plugins(set(methods)))
    return methods


def names(**where) -> tuple[str, ...]:
    """The methods' names, those whose attributes equal ``where`` (``kind=CENTRALISED``,
    ``ladder=True``, ...)."""
    return tuple(n for n, m in registry().items() if all(getattr(m, k) == v for k, v in where.items()))


def get(name: str) -> Method:
    try:
        return registry()[name]
    except (KeyError, TypeError):
        raise CableMJError(f"unknown method {name!r}; expected one of {', '.join(registry())}") from None


def fallback_tasks(task: str) -> tuple[str, ...]:
    """The tasks whose controllers serve ``task``, best first: itself, then reach-random (trained
    for every level), then reach."""
    return tuple(dict.fromkeys((task, "reach-random", "reach")))


def controller_for(method: str, n_robots: int, task: str = "reach") -> tuple[Path, str]:
    """The shipped file ``method`` runs on ``task`` for ``n_robots`` robots and the task it was
    trained on (see the module docstring), or a one-line error that says how to train one."""
    get_task(task)
    spec = get(method)
    for trained_on in fallback_tasks(task):
        path = spec.shipped_file(n_robots, trained_on)
        if path.exists():
            return path, trained_on
    team = f" for {n_robots} robots" if spec.per_team else ""
    names_ = ", ".join(spec.shipped_file(n_robots, t).name for t in fallback_tasks(task))
    hint = spec.train_hint.format(n=n_robots) + ("" if task == "reach" else f" --task {task}")
    raise CableMJError(
        f"method {method!r} has no shipped controller{team} (controllers/{names_} missing)"
        + (f"; train one with `{hint}`" if spec.train_hint else "")
    )


def load_policy(method: str, params: CableParams, path: str | Path | None = None, task: str = "reach"):
    """The team policy of ``method`` for ``params.n_robots`` robots, from ``path`` or the shipped
    file for ``task`` (:func:`controller_for`)."""
    spec = get(method)
    if path is not None and not spec.takes_file:
        raise CableMJError(f"the {spec.title} takes no controller file")
    if spec.takes_file:
        if path is None:
            path, _ = controller_for(method, params.n_robots, task)
        elif not Path(path).exists():
            raise CableMJError(f"controller file not found: {show(path)}")
    policy = spec.make_policy(params, task, None if path is None else Path(path))
    if getattr(policy, "n_robots", params.n_robots) != params.n_robots:
        raise CableMJError(
            f"{show(path) if path else method} gives a policy for {policy.n_robots} robots, not {params.n_robots}"
        )
    return policy
