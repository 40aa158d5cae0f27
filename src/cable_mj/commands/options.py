"""Options several commands share: ``--set`` for physical parameters, ``--threads``, and the
options generated from a config dataclass (as CleanRL does with its ``Args``): every field is
an option named after it, its ``#:`` comment is the help and the dataclass says the default."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import re
import types
import typing

from cable_mj.envs.tasks import TASKS, get_task
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams

#: The physics backends' names (:data:`cable_mj.physics.backends.BACKENDS`, which imports them all).
BACKEND_NAMES = ("twin", "mujoco", "warp")


# -- --set key=value -------------------------------------------------------------------------------


def add_set_option(parser: argparse.ArgumentParser) -> None:
    names = ", ".join(f.name for f in dataclasses.fields(CableParams) if f.name != "n_robots")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a physical parameter (repeatable; recorded in the output): {names}",
    )


def _parse_value(key: str, text: str, kind) -> object:
    if kind is float:
        try:
            return float(text)
        except ValueError:
            raise CableMJError(f"--set {key}: {text!r} is not a number") from None
    try:  # robot_positions: a JSON list of [x, y]
        return json.loads(text)
    except (ValueError, RecursionError):
        raise CableMJError(f"--set {key}: {text!r} is not a JSON list of [x, y] pairs") from None


def parse_settings(settings: list[str]) -> dict:
    """``KEY=VALUE`` items as {field: value} (names and number syntax checked; the values are
    validated by ``CableParams`` itself)."""
    hints = typing.get_type_hints(CableParams)
    fields = {f.name for f in dataclasses.fields(CableParams)}
    changes = {}
    for item in settings:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep:
            raise CableMJError(f"--set expects KEY=VALUE, got {item!r}")
        if key == "n_robots":
            raise CableMJError("--set n_robots: give the team size with --robots")
        if key not in fields:
            raise CableMJError(f"--set: unknown parameter {key!r}; see --help for the list")
        changes[key] = _parse_value(key, text.strip(), float if hints[key] is float else object)
    return changes


def params_from_args(n_robots: int, settings: list[str], task: str = "reach") -> CableParams:
    """``CableParams`` for ``n_robots`` robots: the task's nominal system with each ``KEY=VALUE``
    applied over it (validated by ``CableParams`` itself, so an override can never build an
    invalid system)."""
    params = CableParams(n_robots=n_robots, **{**dict(get_task(task).overrides), **parse_settings(settings)})
    if params.n_robots != n_robots:
        raise CableMJError(f"--set robot_positions gives {params.n_robots} robots, but --robots is {n_robots}")
    return params


def add_task_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--task",
        choices=tuple(TASKS),
        default="reach",
        help=f"{what} (default: reach, the paper's operating point; see cable_mj.envs.tasks)",
    )


# -- --threads ---------------------------------------------------------------------------------------


def set_numba_threads(threads: int | None) -> None:
    """numba's threads for this run: ``threads`` (checked), or every core; after the other checks
    (numba takes a second to import)."""
    import numba

    numba.set_num_threads(check_threads(threads) or numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def check_threads(threads: int | None) -> int | None:
    """``threads`` in 1..the machine's numba threads (None: all of them)."""
    import numba

    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # set at numba's import
    if threads is not None and not 1 <= threads <= most:
        raise CableMJError(f"--threads must lie in 1..{most} (this machine's cores), got {threads}")
    return threads


# -- options from a config dataclass ---------------------------------------------------------------


def field_help(cls) -> dict[str, str]:
    """Each field's ``#:`` comment block (the lines right above it), joined into one line."""
    notes, block = {}, []
    for line in inspect.getsource(cls).splitlines():
        text = line.strip()
        if text.startswith("#:"):
            block.append(text[2:].strip())
            continue
        match = re.match(r"(\w+)\s*:", text)
        if match and block:
            notes[match.group(1)] = " ".join(block)
        block = []
    return notes


def _option_type(hint):
    """(argparse kwargs) for a field's type: numbers, bools, strings, ``int | None``, tuples."""
    if hint is bool:
        return {"action": argparse.BooleanOptionalAction}
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        (inner,) = [a for a in typing.get_args(hint) if a is not type(None)]

        def maybe(text):
            return None if text.lower() == "none" else inner(text)

        maybe.__name__ = inner.__name__
        return {"type": maybe, "metavar": f"{inner.__name__.upper()}|none"}
    if typing.get_origin(hint) is tuple:
        return {"type": typing.get_args(hint)[0], "nargs": "+"}
    return {"type": hint}


def add_config_options(parser: argparse.ArgumentParser, cls, defaults, skip: tuple[str, ...] = ()) -> None:
    """One option per field of ``cls``; ``defaults`` (an instance) shows the defaults in the help.
    Unset options stay absent from the namespace, so per-team defaults can apply."""
    hints, notes = typing.get_type_hints(cls), field_help(cls)
    group = parser.add_argument_group(f"{cls.__name__} (every setting of the run)")
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        default = getattr(defaults, f.name)
        shown = " ".join(map(str, default)) if isinstance(default, tuple) else default
        kwargs = _option_type(hints[f.name])
        if "choices" in f.metadata:
            kwargs["choices"] = f.metadata["choices"]
        group.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f.name,
            default=argparse.SUPPRESS,
            help=f"{notes.get(f.name, '')} (default: {shown})".strip(),
            **kwargs,
        )


def config_settings(cls, args: argparse.Namespace) -> dict:
    """The config fields given on the command line."""
    given = [f.name for f in dataclasses.fields(cls) if hasattr(args, f.name)]
    return {name: tuple(v) if isinstance(v := getattr(args, name), list) else v for name in given}
