"""A hostile tester's catalogue: bad or edge-case inputs to the CLI and the Python API, each run
in a fresh sandbox and classified.

- clean: a bad input ended in exit status 2 (or ``CableMJError``) with at most two lines on
  stderr; an edge case that must work gave the right result;
- traceback: any other exception escaped;
- silent: a bad input was accepted (exit 0 / no error);
- lost: a shipped controller or an existing file changed, or a temp/lock file was left.

``python tests/hostile.py`` prints the counts; ``tests/test_hostile.py`` asserts every case is
clean.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cable_mj import cli, gl
from cable_mj.errors import CableMJError
from cable_mj.io import controller_files as controller_io
from cable_mj.io.outputs import TEMP_INFIX

SHIPPED = controller_io.SHIPPED_DIR
TARGETS = [[0.05, 0.02], [0.0, -0.05]]
SHORT = ["--set", "episode_s=0.2", "--set", "hold_s=0.1"]


@dataclasses.dataclass
class Case:
    name: str
    run: Callable[[Path], object]  # CLI: returns argv; API: a callable that should raise CableMJError
    expect: str = "error"  # or "ok"
    setup: Callable[[Path], None] | None = None
    check: Callable[[Path, str, str], bool] | None = None  # (sandbox, stdout, stderr) -> result right?
    api: bool = False
    env: dict | None = None


def _digest(root: Path) -> dict[str, str]:
    if not root.exists():
        return {}
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(root.rglob("*"))
        if not p.is_fifo()
    }


def _sandbox(root: Path) -> None:
    (root / "t.json").write_text(json.dumps(TARGETS))
    (root / "existing.json").write_text("a result someone kept\n")
    (root / "d").mkdir()
    (root / "f").write_text("a file")
    for name in ("gfs3.json", "qlearn3.json", "qlearn3.table.npz", "gfs-shared.json", "ppo3.json"):
        shutil.copy(SHIPPED / name, root / name)


def run_case(case: Case, root: Path) -> tuple[str, str]:
    """(outcome, detail) of one case in the empty directory ``root``."""
    old_cwd, old_env, old_rejected = os.getcwd(), dict(os.environ), gl.REJECTED
    _sandbox(root)
    if case.setup:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            case.setup(root)
    before_shipped, before = _digest(SHIPPED), _digest(root)
    out, err = io.StringIO(), io.StringIO()
    os.chdir(root)
    os.environ.update(case.env or {})
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            if case.api:
                case.run(root)
                code = 0
            else:
                try:
                    code = cli.main([str(a) for a in case.run(root)])
                except SystemExit as stop:  # argparse
                    code = stop.code
    except CableMJError as error:
        code, message = (2, str(error)) if case.api else (None, repr(error))
        if code is None:
            return "traceback", message
        err.write(message + "\n")
    except Exception as error:  # noqa: BLE001 - exactly what the catalogue counts
        return "traceback", f"{type(error).__name__}: {error}"
    finally:
        os.chdir(old_cwd)
        os.environ.clear()
        os.environ.update(old_env)
        gl.REJECTED = old_rejected
    lines = [line for line in err.getvalue().split("\n") if line.strip() and "\r" not in line]  # not progress bars
    if _digest(SHIPPED) != before_shipped:
        return "lost", "a shipped controller changed"
    after = _digest(root)
    changed = [k for k, v in before.items() if after.get(k) != v]
    if changed and not (case.expect == "ok" and case.check):
        return "lost", f"changed {changed}"
    stray = [k for k in after if TEMP_INFIX in k or k.endswith(".lock")]
    if stray:
        return "lost", f"left {stray}"
    if case.expect == "error":
        if code == 0:
            return "silent", "accepted"
        if code != 2 or len(lines) > 2 or "Traceback" in err.getvalue():
            return "traceback", f"exit {code}, stderr {err.getvalue()[-300:]!r}"
    elif code != 0:
        return "wrong", f"exit {code}: {err.getvalue()[-300:]!r}"
    if case.check and not case.check(root, out.getvalue(), err.getvalue()):
        return "wrong", "result check failed"
    return "clean", (lines[-1] if lines else out.getvalue().strip()[-120:])


# -- the catalogue ------------------------------------------------------------------------------------


def evaluate(*extra, method="baseline", robots=3, short=True):
    def argv(root):
        return [
            "evaluate",
            "--method",
            method,
            "--robots",
            robots,
            "--backend",
            "twin",
            "--targets",
            root / "t.json",
            *(SHORT if short else []),
            *extra,
        ]

    return argv


def write(name: str, content: bytes | str | Callable[[Path], bytes | str]):
    def setup(root):
        data = content(root) if callable(content) else content
        (root / name).write_bytes(data.encode() if isinstance(data, str) else data)

    return setup


def edit_json(source: str, name: str, change: Callable[[dict], None]):
    def content(root):
        doc = json.loads((root / source).read_text())
        change(doc)
        return json.dumps(doc)

    return write(name, content)


def _set(path, value):
    def change(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return change


def _truncate(source: str, name: str, fraction: float):
    return write(name, lambda root: (root / source).read_bytes()[: int(len((root / source).read_bytes()) * fraction)])


# -- files that would run code if unpickled: the marker must never appear -----------------------------

MARKER = "pwned"


class _Plant:
    """Unpickled, this creates the file ``MARKER`` in the working directory (the sandbox)."""

    def __reduce__(self):
        return open, (MARKER, "w")


def pickled_file(kind: str) -> Callable[[Path], bytes]:
    """A file whose loading by any unpickler leaves the marker: a raw pickle, a torch checkpoint
    (a zip holding a pickle), or an ``.npz`` holding an object array."""

    def make(root):
        buf = io.BytesIO()
        if kind == "pickle":
            import pickle

            pickle.dump({"config": {}, "agent": _Plant()}, buf)
        elif kind == "torch":
            import torch

            torch.save({"config": {}, "agent": _Plant()}, buf)
        else:
            np.savez(
                buf, record=np.array([_Plant()], dtype=object), **{"agent.log_std": np.array([_Plant()], dtype=object)}
            )
        return buf.getvalue()

    return make


def no_marker(root: Path, out: str, err: str) -> bool:
    return not (root / MARKER).exists()


def cli_cases() -> list[Case]:
    c: list[Case] = []
    add = c.append
    # team and options
    for robots in ("2", "0", "-1", "1001", "100000", "x", "3.5", ""):
        add(Case(f"evaluate --robots {robots!r}", evaluate(robots=robots)))
    for extra in (
        ["--disable-robot", "3"],
        ["--disable-robot", "-1"],
        ["--threads", "0"],
        ["--threads", "99"],
        ["--threads", "-3"],
        ["--backend", "bullet"],
        ["--method", "sac"],
    ):
        add(Case(f"evaluate {' '.join(extra)}", evaluate(*extra)))
    # targets files
    bad_targets = {
        "missing": None,
        "a directory": "DIR",
        "not UTF-8": b"\xff\xfe[[0,0]]",
        "empty": b"",
        "nested 100000 deep": "[" * 100000,
        "an object": "{}",
        "an empty list": "[]",
        "triples": "[[0.1, 0.0, 0.0]]",
        "booleans": "[[true, false]]",
        "strings": '[["0.1", "0"]]',
        "NaN": "[[NaN, 0.0]]",
        "outside the workspace": "[[0.45, 0.3]]",
        "1e400": "[[1e400, 0]]",
        "a huge integer": "[[" + "9" * 500 + ", 0]]",
        "ragged": "[[0.1, 0.0], [0.1]]",
        "null": "null",
        "a number": "3",
    }
    for label, content in bad_targets.items():

        def argv(root, label=label):
            return [
                "evaluate",
                "--method",
                "baseline",
                "--robots",
                "3",
                "--backend",
                "twin",
                "--targets",
                root / ("d" if label == "a directory" else "bad_targets.json"),
                *SHORT,
            ]

        setup = None if content in (None, "DIR") else write("bad_targets.json", content)
        add(Case(f"evaluate --targets {label}", argv, setup=setup))

    # controller files
    def ctrl(name, method="gfs"):
        return lambda root: [
            "evaluate",
            "--method",
            method,
            "--robots",
            "3",
            "--backend",
            "twin",
            "--targets",
            root / "t.json",
            "--controller",
            root / name,
            *SHORT,
        ]

    add(Case("--controller missing", ctrl("nope.json")))
    add(Case("--controller a directory", ctrl("d")))
    add(Case("--controller not UTF-8", ctrl("c.json"), setup=write("c.json", b"\x80\x81")))
    add(Case("--controller random bytes", ctrl("c.json"), setup=write("c.json", os.urandom(300))))
    add(Case("--controller nested deep", ctrl("c.json"), setup=write("c.json", '{"a":' * 50000)))
    add(Case("--controller empty", ctrl("c.json"), setup=write("c.json", "")))
    add(Case("--controller truncated gfs", ctrl("c.json"), setup=_truncate("gfs3.json", "c.json", 0.5)))
    add(Case("--controller truncated qlearn", ctrl("c.json", "qlearn"), setup=_truncate("qlearn3.json", "c.json", 0.7)))
    add(Case("--controller of another kind", ctrl("qlearn3.json", "gfs")))
    add(
        Case(
            "--controller for 5 robots",
            lambda root: evaluate("--controller", SHIPPED / "gfs5.json", method="gfs")(root),
        )
    )
    for label, path, value in [
        ("schema version 99", ["schema_version"], 99),
        ("schema missing", ["schema"], None),
        ("schema version true", ["schema_version"], True),
        ("n_robots 2.5", ["n_robots"], 2.5),
        ("metadata a list", ["metadata"], []),
        ("controller a list", ["controller"], []),
        ("frame unknown", ["controller", "frame"], "polar"),
        ("frame a list", ["controller", "frame"], ["world"]),
        ("systems missing", ["controller", "systems"], None),
        ("two systems", ["controller", "systems"], [{}, {}]),
        ("a system that is a number", ["controller", "systems", 0], 7),
        ("rule text", ["controller", "systems", 0, "rules", 3], "rho=mf9 -> out1"),
        ("rule out of range", ["controller", "systems", 0, "rules", 0], "rho=mf1 & phi=mf1 & vx=mf1 & vy=mf1 -> out6"),
        ("triangle of booleans", ["controller", "systems", 0, "output", "out1"], [True, False, True]),
        ("triangle NaN", ["controller", "systems", 0, "output", "out1"], [float("nan"), 0, 1]),
        ("triangle inf", ["controller", "systems", 1, "inputs", "rho", "mf2"], [-0.1, 0.0, float("inf")]),
        ("inputs missing", ["controller", "systems", 2, "inputs"], None),
    ]:
        add(Case(f"gfs controller: {label}", ctrl("c.json"), setup=edit_json("gfs3.json", "c.json", _set(path, value))))
    for label, path, value in [
        ("NaN weight", ["controller", "robots", 0, "w1", 0, 0], float("nan")),
        ("inf bias", ["controller", "robots", 1, "b2"], float("inf")),
        ("weights of strings", ["controller", "robots", 0, "w2"], ["a"] * 30),
        ("w1 ragged", ["controller", "robots", 0, "w1", 1], [0.1]),
        ("b2 a list", ["controller", "robots", 0, "b2"], [1, 2]),
        ("a network missing", ["controller", "robots"], [{}]),
    ]:
        add(
            Case(
                f"qlearn controller: {label}",
                ctrl("c.json", "qlearn"),
                setup=edit_json("qlearn3.json", "c.json", _set(path, value)),
            )
        )

    # the greedy tables (version 1: beside the file; version 2: inside it)
    def v1_pair(table: Callable[[Path], bytes]):
        def setup(root):
            shutil.copy(root / "qlearn3.json", root / "c.json")
            (root / "c.table.npz").write_bytes(table(root))

        return setup

    def npz(**arrays):
        def make(root):
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            return buf.getvalue()

        return make

    config = json.loads((SHIPPED / "qlearn3.json").read_text())["metadata"]["hyperparameters"]
    add(
        Case(
            "v1 table truncated",
            ctrl("c.json", "qlearn-table"),
            setup=v1_pair(lambda root: (root / "qlearn3.table.npz").read_bytes()[:200]),
        )
    )
    add(Case("v1 table empty", ctrl("c.json", "qlearn-table"), setup=v1_pair(lambda root: b"")))
    add(Case("v1 table missing", ctrl("gfs3.json", "qlearn-table")))
    add(
        Case(
            "v1 table actions out of range",
            ctrl("c.json", "qlearn-table"),
            setup=v1_pair(npz(actions=np.full((3, 405), 9, np.int8), config=np.array(json.dumps(config)))),
        )
    )
    add(
        Case(
            "v1 table of another run",
            ctrl("c.json", "qlearn-table"),
            setup=v1_pair(npz(actions=np.zeros((3, 405), np.int8), config=np.array(json.dumps({**config, "seed": 7})))),
        )
    )
    add(
        Case(
            "v1 table wrong shape",
            ctrl("c.json", "qlearn-table"),
            setup=v1_pair(npz(actions=np.zeros((3, 7), np.int8), config=np.array(json.dumps(config)))),
        )
    )
    add(Case("v1 table without config", ctrl("c.json", "qlearn-table"), setup=v1_pair(npz(actions=np.zeros(3)))))
    add(
        Case(
            "v1 table is a pickle",
            ctrl("c.json", "qlearn-table"),
            setup=v1_pair(npz(actions=np.array([{}], dtype=object), config=np.array("{}"))),
        )
    )
    v2 = {"schema_version": 2, "metadata": {"config": config}}

    def v2_tables(actions):
        def change(doc):
            doc.update(schema_version=2, metadata={"config": config})
            doc["controller"]["systems"] = doc["controller"].pop("robots")
            doc["controller"]["greedy_tables"] = actions

        return edit_json("qlearn3.json", "c.json", change)

    add(Case("v2 table action 9 of 9 levels", ctrl("c.json", "qlearn-table"), setup=v2_tables([[9] * 405] * 3)))
    add(Case("v2 table action -2", ctrl("c.json", "qlearn-table"), setup=v2_tables([[-2] * 405] * 3)))
    add(Case("v2 table of strings", ctrl("c.json", "qlearn-table"), setup=v2_tables([["a"] * 405] * 3)))
    add(Case("v2 table short", ctrl("c.json", "qlearn-table"), setup=v2_tables([[0] * 404] * 3)))
    add(Case("v2 table missing", ctrl("c.json", "qlearn-table"), setup=v2_tables(None)))
    add(
        Case(
            "v2 table bad settings",
            ctrl("c.json", "qlearn-table"),
            setup=edit_json("qlearn3.json", "c.json", lambda d: d.update(v2, metadata={"config": {"alpha": 5}})),
        )
    )
    # --set
    for item in (
        "stiffness=True",
        "stiffness=nan",
        "stiffness=-1",
        "mass=0",
        "hold_s=-1",
        "hold_s=nan",
        "hold_s=30",
        "hold_s=0.0005",
        "reel_max=0.01",
        "reel_max=1.0",
        "episode_s=0.01",
        "episode_s=0.021",
        "episode_s=inf",
        "timestep=0.002",
        "control_period=0.0215",
        "table_damping=-1",
        "arrival_radius=0",
        "workspace_scale=2",
        "break_length=1.2",
        "initial_cable_length=0.9",
        "radius=0.01",
        "radius=2",
        "n_robots=5",
        "colour=red",
        "stiffness",
        "=3",
        "mass=1e400",
        "robot_positions=[[0,0.5],[0,0.5],[0.4,-0.3]]",
        "robot_positions=[[0,0.5],[0.001,-0.5],[0.002,0.0]]",
        "robot_positions=[[0,0.5],[-0.4,-0.3],[0.4,-0.3],[0,0]]",
        "robot_positions=[[1,0],[2,0],[3,0]]",
        "robot_positions=not json",
        "robot_positions=[1,2,3]",
        "robot_positions=[[true,0],[0,1],[1,1]]",
    ):
        add(Case(f"--set {item}", evaluate("--set", item)))
    # outputs
    for label, path in [
        ("a directory", "d"),
        ("under a file", "f/x.json"),
        ("empty", ""),
        ("/proc", "/proc/version"),
        ("a NUL byte", "a\x00b.json"),
        ("in a process's /proc", "/proc/1/x.json"),
    ]:
        add(Case(f"evaluate --json {label}", evaluate("--json", path)))
    add(
        Case(
            "evaluate --json /dev/full (after the compute)",
            evaluate("--json", "/dev/full"),
            check=lambda root, out, err: "succeed" in out and "nothing was written" in err,
        )
    )
    add(
        Case(
            "evaluate --json /dev/null",
            evaluate("--json", "/dev/null"),
            expect="ok",
            check=lambda root, out, err: os.path.exists("/dev/null") and not os.path.isfile("/dev/null"),
        )
    )
    add(
        Case(
            "evaluate --json a new nested path",
            evaluate("--json", "a/b/c.json"),
            expect="ok",
            check=lambda root, out, err: json.loads((root / "a/b/c.json").read_text())["n"] == 2,
        )
    )

    def linked(root):
        (root / "real.json").write_text("old")
        (root / "link.json").symlink_to("real.json")

    add(
        Case(
            "evaluate --json a symlink",
            evaluate("--json", "link.json"),
            expect="ok",
            setup=linked,
            check=lambda root, out, err: (
                (root / "link.json").is_symlink() and json.loads((root / "real.json").read_text())["n"] == 2
            ),
        )
    )
    add(
        Case(
            "evaluate --set an irregular layout",
            evaluate("--set", "robot_positions=[[0,0.5],[-0.4,-0.3],[0.4,-0.3]]", "--json", "s.json"),
            expect="ok",
            check=lambda root, out, err: (
                json.loads((root / "s.json").read_text())["params"]["robot_positions"]
                == [[0, 0.5], [-0.4, -0.3], [0.4, -0.3]]
            ),
        )
    )
    add(
        Case(
            "evaluate --set recorded",
            evaluate("--set", "stiffness=80", "--json", "s.json"),
            expect="ok",
            check=lambda root, out, err: json.loads((root / "s.json").read_text())["params"]["stiffness"] == 80,
        )
    )
    add(Case("evaluate a version-1 shipped controller", evaluate(method="qlearn-table"), expect="ok"))

    # training
    def train(method, *extra):
        return lambda root: ["train", method, "--robots", "3", *extra]

    for extra in (
        ["--population", "1"],
        ["--generations", "0"],
        ["--mutation-rate", "2"],
        ["--crossover-rate", "nan"],
        ["--seed", "-1"],
        ["--elite", "-1"],
        ["--scenarios", "0"],
        ["--tournament", "0"],
        ["--seeded-fraction", "1.5"],
        ["--out", "d"],
        ["--out", "x.txt"],
        ["--out", "f/x.json"],
        ["--checkpoint", "d"],
        ["--threads", "0"],
        ["--threads", "99"],
        ["--set", "mass=-1"],
        ["--robots", "2"],
        ["--resume", "--out", "r.json"],
        ["--population", "x"],
    ):
        add(Case(f"train gfs {' '.join(extra)}", train("gfs", *extra)))
    for extra in (
        ["--episodes", "0"],
        ["--alpha", "2"],
        ["--gamma", "1"],
        ["--variant", "double"],
        ["--slew", "0"],
        ["--rho-edges-m", "-1"],
        ["--rho-edges-m", "0.1", "0.05"],
        ["--volt-offsets", "nan"],
        ["--eps-start", "1.5"],
        ["--val-fraction", "1"],
        ["--lr", "0"],
        ["--frame", "polar"],
        ["--batch", "0"],
        ["--out", "d"],
        ["--resume", "--out", "r.json"],
    ):
        add(Case(f"train qlearn {' '.join(extra)}", train("qlearn", *extra)))
    for label, content in [
        ("empty", b""),
        ("truncated", b"PK\x03\x04" + b"\0" * 30),
        ("not a zip", b"hello"),
        ("a directory", None),
    ]:

        def setup(root, content=content):
            if content is None:
                (root / "r.ckpt.npz").mkdir()
            else:
                (root / "r.ckpt.npz").write_bytes(content)

        for method in ("gfs", "qlearn"):
            add(
                Case(
                    f"train {method} --resume from a checkpoint: {label}",
                    train(method, "--resume", "--out", "r.json"),
                    setup=setup,
                )
            )
    add(
        Case(
            "train gfs --resume from a checkpoint of other settings",
            train(
                "gfs",
                "--resume",
                "--out",
                "r.json",
                "--population",
                "5",
                "--scenarios",
                "1",
                "--validation",
                "1",
                "--generations",
                "1",
                "--set",
                "episode_s=0.2",
                "--set",
                "hold_s=0.1",
            ),
            setup=lambda root: (
                cli.main(
                    [
                        "train",
                        "gfs",
                        "--out",
                        str(root / "r.json"),
                        "--population",
                        "4",
                        "--scenarios",
                        "1",
                        "--validation",
                        "1",
                        "--generations",
                        "1",
                        "--set",
                        "episode_s=0.2",
                        "--set",
                        "hold_s=0.1",
                    ]
                )
                and None
            ),
        )
    )
    add(
        Case(
            "train gfs writing to a full device (after the training)",
            train(
                "gfs",
                "--out",
                "full.json",
                "--population",
                "4",
                "--scenarios",
                "1",
                "--validation",
                "1",
                "--generations",
                "1",
                "--set",
                "episode_s=0.2",
                "--set",
                "hold_s=0.1",
            ),
            setup=lambda root: (root / "full.json").symlink_to("/dev/full"),
            check=lambda root, out, err: (
                "validation" in out and "--resume" in err and (root / "full.ckpt.npz").exists()
            ),
        )
    )
    # show, render, study, build-models
    for label, argv in [
        ("a directory", ["show", "d"]),
        ("missing", ["show", "nope.json"]),
        ("a Q-learning file", ["show", "qlearn3.json"]),
        ("not UTF-8", ["show", "c.json"]),
        ("--out a directory", ["show", "gfs3.json", "--out", "d"]),
        ("--out not .png", ["show", "gfs3.json", "--out", "x.jpg"]),
        ("--fis under a file", ["show", "gfs3.json", "--fis", "f"]),
    ]:
        add(Case(f"show {label}", lambda root, argv=argv: argv, setup=write("c.json", b"\xff")))
    for label, extra in [
        ("--fps 0", ["--fps", "0"]),
        ("--width 15", ["--width", "15"]),
        ("--out .avi", ["--out", "x.avi"]),
        ("--out a directory", ["--out", "d"]),
        ("--target outside", ["--target", "0.45", "0.3"]),
        ("--target nan", ["--target", "nan", "0"]),
        ("--seconds 0.01", ["--seconds", "0.01"]),
        ("--seconds -1", ["--seconds", "-1"]),
        ("--seconds inf", ["--seconds", "inf"]),
        ("--method sac", ["--method", "sac"]),
    ]:
        add(
            Case(
                f"render {label}",
                lambda root, extra=extra: [
                    "render",
                    "--target",
                    "0",
                    "0",
                    "--out",
                    "v.mp4",
                    "--seconds",
                    "0.1",
                    *extra,
                ],
            )
        )
    add(
        Case(
            "render with MUJOCO_GL=bogus",
            lambda root: ["render", "--target", "0", "0", "--out", "v.mp4", "--seconds", "0.1"],
            setup=lambda root: setattr(gl, "REJECTED", "bogus"),
        )
    )
    add(
        Case(
            "render with MUJOCO_GL=off",
            lambda root: ["render", "--target", "0", "0", "--out", "v.mp4"],
            env={"MUJOCO_GL": "off"},
        )
    )
    for label, out in [("a file", "f"), ("a directory of other files", "."), ("someone's directory", "mine")]:

        def setup(root):
            (root / "mine").mkdir()
            (root / "mine" / "thesis.tex").write_text("precious")

        add(Case(f"study --out {label}", lambda root, out=out: ["study", "--quick", "--out", out], setup=setup))
    add(Case("build-models --out a file", lambda root: ["build-models", "--out", "f"]))
    add(Case("train nothing", lambda root: ["train"]))
    add(Case("no command", lambda root: []))
    c += ppo_cli_cases() + sweep_cases() + newer_cli_cases()
    return c


#: A PPO run of a few seconds (the sweep's tiny budget).
TINY_PPO = [
    "--total-env-steps",
    "64",
    "--num-envs",
    "8",
    "--num-steps",
    "8",
    "--minibatch-size",
    "64",
    "--eval-every",
    "1",
    "--val-targets",
    "1",
]


def ppo_cli_cases() -> list[Case]:
    c: list[Case] = []
    add = c.append

    def ppo(*extra):
        return lambda root: ["train", "ppo", "--robots", "3", *extra]

    for extra in (
        ["--max-grad-norm", "-1"],
        ["--smooth-coef", "-5"],
        ["--hidden", "-3"],
        ["--hidden", "0"],
        ["--vf-coef", "nan"],
        ["--ent-coef", "inf"],
        ["--lr", "0"],
        ["--lr", "nan"],
        ["--gamma", "1"],
        ["--gae-lambda", "1.5"],
        ["--clip-coef", "0"],
        ["--init-log-std", "nan"],
        ["--reward-scale", "0"],
        ["--break-penalty", "-1"],
        ["--num-envs", "100000000"],
        ["--num-envs", "0"],
        ["--num-steps", "-1"],
        ["--minibatch-size", "0"],
        ["--total-env-steps", "0"],
        ["--seed", "-1"],
        ["--torch-threads", "0"],
        ["--robots", "2"],
        ["--robots", "1001"],
        ["--robots", "3.5"],
        ["--task", "swim"],
        ["--hidden", *["64"] * 17],
        ["--hidden", "100000"],
        ["--out", "d"],
        ["--out", "x.txt"],
        ["--out", "f/x.json"],
        ["--out", "/dev/full/x.json"],
        ["--out", "/proc/version.json"],
        ["--checkpoint", "d"],
        ["--threads", "0"],
        ["--set", "mass=-1"],
        ["--set", "max_voltage=1e300"],
        ["--set", "rho_scale=1e-300"],
        ["--set", "colour=red"],
        ["--set", "robot_positions=[[0,0.5],[-0.4,-0.3],[0.4,-0.3]]"],
        ["--resume", "--out", "r.json"],
    ):
        add(Case(f"train ppo {' '.join(extra[:3])}", ppo(*extra)))
    for label, content in [
        ("empty", b""),
        ("truncated", b"PK\x03\x04" + b"\0" * 30),
        ("not a zip", b"hello"),
        ("a directory", None),
        ("a pickle that plants a file", pickled_file("pickle")),
        ("a torch checkpoint that plants a file", pickled_file("torch")),
        ("an npz of objects that plants a file", pickled_file("npz")),
    ]:

        def setup(root, content=content):
            if content is None:
                (root / "r.ckpt.npz").mkdir()
            else:
                (root / "r.ckpt.npz").write_bytes(content(root) if callable(content) else content)

        add(
            Case(
                f"train ppo --resume from a checkpoint: {label}",
                ppo("--resume", "--out", "r.json", *TINY_PPO),
                setup=setup,
                check=no_marker,
            )
        )
    add(
        Case(
            "train ppo --resume --checkpoint a torch file that plants a file",
            ppo("--resume", "--out", "r.json", "--checkpoint", "r.ckpt.pt", *TINY_PPO),
            setup=write("r.ckpt.pt", pickled_file("torch")),
            check=no_marker,
        )
    )
    add(
        Case(
            "train ppo --resume from a checkpoint of other settings",
            ppo("--resume", "--out", "r.json", *TINY_PPO, "--seed", "1"),
            setup=lambda root: (
                cli.main(["train", "ppo", "--robots", "3", "--out", str(root / "r.json"), *TINY_PPO]) and None
            ),
        )
    )
    add(
        Case(
            "train ppo --set a physical parameter",
            ppo("--out", "p.json", *TINY_PPO, "--set", "stiffness=80"),
            expect="ok",
            check=lambda root, out, err: (
                json.loads((root / "p.json").read_text())["metadata"]["hyperparameters"]["physics"]
                == [["stiffness", 80.0]]
            ),
        )
    )
    for label, path, value in [
        ("NaN bias", ["controller", "systems", 0, "layers", 0, "b", 0], float("nan")),
        ("inf weight", ["controller", "systems", 0, "layers", 1, "w", 0, 0], float("inf")),
        ("string weight", ["controller", "systems", 0, "layers", 0, "w", 0, 0], "x"),
        ("no layers", ["controller", "systems", 0, "layers"], []),
    ]:
        add(
            Case(
                f"ppo controller: {label}",
                lambda root: [
                    "evaluate",
                    "--method",
                    "ppo",
                    "--robots",
                    "3",
                    "--backend",
                    "twin",
                    "--targets",
                    root / "t.json",
                    "--controller",
                    root / "c.json",
                    *SHORT,
                ],
                setup=edit_json("ppo3.json", "c.json", _set(path, value)),
                check=lambda root, out, err: "c.json" in err,
            )
        )
    return c


def sweep_cases() -> list[Case]:
    """Each fails before Ray starts (a sweep that reached Ray would take seconds, not milliseconds)."""
    c: list[Case] = []
    add = c.append

    def sweep(*extra, out="sw"):
        return lambda root: [
            "sweep",
            "--methods",
            "ppo",
            "--robots",
            "3",
            "--seeds",
            "1",
            "--budget",
            "tiny",
            "--out",
            out,
            *extra,
        ]

    for label, argv in [
        ("--out a file", sweep(out="f")),
        ("--out under a file", sweep(out="f/sw")),
        ("--out /dev/full", sweep(out="/dev/full")),
        ("--out /proc", sweep(out="/proc/sw")),
        ("--out empty", sweep(out="")),
        ("--out a NUL byte", sweep(out="a\x00b")),
        ("--robots 1001", sweep("--robots", "1001")),
        ("--robots 2", sweep("--robots", "2")),
        ("--seeds 0", sweep("--seeds", "0")),
        ("--seeds 100000", sweep("--seeds", "100000")),
        ("--num-cpus 0", sweep("--num-cpus", "0")),
        ("--num-cpus -2", sweep("--num-cpus", "-2")),
        ("--num-cpus with --address", sweep("--num-cpus", "2", "--address", "127.0.0.1:1")),
        ("--address malformed", sweep("--address", "not an address")),
        ("--address port 0", sweep("--address", "localhost:0")),
        ("--address port 70000", sweep("--address", "localhost:70000")),
        ("--address with a path", sweep("--address", "http://x:1/y")),
        ("--address unreachable", sweep("--address", "127.0.0.1:1")),
        ("--address ray:// unreachable", sweep("--address", "ray://127.0.0.1:1")),
        ("--methods sac", sweep("--methods", "sac")),
        ("--tasks swim", sweep("--tasks", "swim")),
        ("--budget huge", sweep("--budget", "huge")),
    ]:
        add(Case(f"sweep {label}", argv))

    # sweep-report on damaged run folders: each is left out with its reason, never a traceback
    for label, damage in SWEEP_DAMAGE.items():
        add(
            Case(
                f"sweep-report: a run whose {label}",
                lambda root: ["sweep-report", "sw", "--no-shipped"],
                expect="ok",
                setup=lambda root, damage=damage: _sweep_folder(root, damage),
                check=lambda root, out, err: (
                    "Left out (1 run" in out
                    and "| gfs | 3 | reach | 1 |" in out
                    and "<" not in (root / "sw" / "sweep.md").read_text()
                ),
            )
        )
    add(
        Case(
            "sweep-report: every run damaged",
            lambda root: ["sweep-report", "sw"],
            setup=lambda root: _sweep_folder(root, SWEEP_DAMAGE["metrics.json is not JSON"], good=False),
        )
    )
    add(Case("sweep-report: no such folder", lambda root: ["sweep-report", "nowhere"]))
    add(Case("sweep-report: a file", lambda root: ["sweep-report", "f"]))
    add(
        Case(
            "sweep-report --out a file",
            lambda root: ["sweep-report", "sw", "--out", "f"],
            setup=lambda root: _sweep_folder(root, None),
        )
    )
    return c


def _run_files(folder: Path, spec: dict, successes: int = 1, budget: str = "tiny", commit: str = "abc1234") -> None:
    from cable_mj.reports.sweep_files import write_metrics

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "controller.json").write_text("{}")
    row = {
        "target": [0.05, 0.0],
        "success": False,
        "arrived": True,
        "arrival_s": 1.5,
        "cost": 1.0,
        "sse_m": 0.01,
        "broken": False,
        "t_end": 20.0,
        "settling_s": None,
        "energy_j": 1.0,
        "mean_abs_dv_v": 0.1,
        "ripple_v": 0.1,
    }
    (folder / "episodes.json").write_text(json.dumps([{**row, "success": k < successes} for k in range(4)]))
    (folder / "curve.json").write_text(json.dumps([{"env_steps": 10, "wall_s": None, "success": 0.5}]))
    (folder / "config.json").write_text(json.dumps({"spec": spec, "budget": budget, "config": {}, "commit": commit}))
    write_metrics(
        folder,
        {
            "spec": spec,
            "test": {"n": 4, "successes": successes, "mean_arrival_s": 1.5, "mean_cost": 1.0},
            "env_steps": 10,
            "wall_s": 1.0,
            "cpu_s": 1.0,
        },
    )


def _sweep_folder(root: Path, damage, good: bool = True) -> None:
    """A sweep folder with one sound gfs run (when ``good``) and one damaged ppo run."""
    spec = {"method": "gfs", "n_robots": 3, "task": "reach", "seed": 0}
    if good:
        _run_files(root / "sw/gfs/n3/reach/seed0", spec)
    if damage is not None:
        bad = {**spec, "method": "ppo"}
        _run_files(root / "sw/ppo/n3/reach/seed0", bad)
        damage(root / "sw/ppo/n3/reach/seed0", bad)


def _rewrite(name: str, change: Callable[[dict], object]):
    def damage(folder, spec):
        doc = json.loads((folder / name).read_text())
        doc = change(doc) or doc
        (folder / name).write_text(json.dumps(doc))

    return damage


def _replant(change: Callable[[dict], None]):
    """Metrics edited and the digest recomputed (a consistent plant): the content checks must catch it."""

    def damage(folder, spec):
        from cable_mj.reports.sweep_files import write_metrics

        doc = json.loads((folder / "metrics.json").read_text())
        doc.pop("files"), doc.pop("digest")
        change(doc)
        write_metrics(folder, doc)

    return damage


def _replant_file(name: str, change: Callable):
    """A run file changed and the digests recomputed (a consistent plant): the content checks must catch it."""

    def damage(folder, spec):
        from cable_mj.reports.sweep_files import write_metrics

        (folder / name).write_text(json.dumps(change(json.loads((folder / name).read_text()))))
        doc = json.loads((folder / "metrics.json").read_text())
        doc.pop("files"), doc.pop("digest")
        write_metrics(folder, doc)

    return damage


SWEEP_DAMAGE = {
    "metrics.json is not JSON": lambda folder, spec: (folder / "metrics.json").write_text("{"),
    "metrics.json is a list": lambda folder, spec: (folder / "metrics.json").write_text("[]"),
    "metrics.json is planted without a digest": _rewrite(
        "metrics.json", lambda d: {k: v for k, v in d.items() if k not in ("files", "digest")}
    ),
    "successes are edited": _rewrite("metrics.json", lambda d: d["test"].update(successes=4)),
    "curve.json is missing": lambda folder, spec: (folder / "curve.json").unlink(),
    "curve.json is replaced": lambda folder, spec: (folder / "curve.json").write_text("[]"),
    "config.json is a directory": lambda folder, spec: (
        (folder / "config.json").unlink(),
        (folder / "config.json").mkdir(),
    ),
    "spec names another folder": _replant(lambda d: d["spec"].update(seed=3)),
    "spec names an unknown method": _replant(lambda d: d["spec"].update(method="<script>x</script>")),
    "test has zero episodes": _replant(lambda d: d["test"].update(n=0, successes=0)),
    "successes exceed episodes": _replant(lambda d: d["test"].update(successes=9)),
    "arrival time is NaN": _replant(lambda d: d["test"].update(mean_arrival_s=float("nan"))),
    "wall time is a string": _replant(lambda d: d.update(wall_s="fast")),
    "spec lacks the seed": _replant(lambda d: d["spec"].pop("seed")),
    "episodes.json is edited": lambda folder, spec: (folder / "episodes.json").write_text("[]"),
    "episodes.json is replanted with rows that lack fields": _replant_file(
        "episodes.json", lambda rows: [{"target": r["target"]} for r in rows]
    ),
    "episodes.json is replanted with other successes": _replant_file(
        "episodes.json", lambda rows: [{**r, "success": True} for r in rows]
    ),
    "config.json is replanted with markup as its commit": _replant_file(
        "config.json", lambda doc: {**doc, "commit": "<b>x</b>"}
    ),
    "folder is named with markup": lambda folder, spec: (folder.parents[2]).rename(folder.parents[3] / "<i>x|y`"),
}


def newer_cli_cases() -> list[Case]:
    c: list[Case] = []
    add = c.append
    add(
        Case(
            "show gfs5 writes no tracked file by default",
            lambda root: ["show", "gfs5"],
            expect="ok",
            check=lambda root, out, err: (root / "runs" / "gfs5_fis.png").exists(),
        )
    )
    add(Case("view with an unreachable display", lambda root: ["view", "--robots", "3"], env={"DISPLAY": ":99"}))
    add(Case("view --robots 2", lambda root: ["view", "--robots", "2"], env={"DISPLAY": ":99"}))
    for label, extra in [
        ("a directory", ["--out", "d"]),
        ("under a file", ["--out", "f/x.json"]),
        ("/dev/full", ["--out", "/dev/full/x.json"]),
    ]:
        add(Case(f"train qlearn --out {label}", lambda root, extra=extra: ["train", "qlearn", "--robots", "3", *extra]))
    return c


# -- the Python API -------------------------------------------------------------------------------------

BAD_VALUES = (float("nan"), float("inf"), -1.0, 0.0, True, "1", None, [1.0])
#: (field, value) pairs of BAD_VALUES that are valid parameters.
VALID = {("table_damping", 0.0), ("hold_s", 0.0), ("robot_positions", None)}


def api_cases() -> list[Case]:
    from cable_mj.envs.policy import baseline_policy
    from cable_mj.envs.rollout import run_episodes
    from cable_mj.envs.target_sets import check_targets
    from cable_mj.methods.gfs import ga as gfs
    from cable_mj.methods.qlearn import learner as qlearning
    from cable_mj.physics.params import CableParams

    c = []
    for f in dataclasses.fields(CableParams):
        for value in BAD_VALUES:
            if not any(f.name == k and value is v or (f.name, value) == (k, v) for k, v in VALID):
                c.append(
                    Case(
                        f"CableParams({f.name}={value!r})",
                        lambda root, k=f.name, v=value: CableParams(**{k: v}),
                        api=True,
                    )
                )
    p = CableParams()
    for label, kwargs in [
        ("threads=0", {"threads": 0}),
        ("threads=1.5", {"threads": 1.5}),
        ("backend='x'", {"backend": "x"}),
        ("targets NaN", {"targets": [[math.nan, 0]]}),
        ("targets empty", {"targets": np.zeros((0, 2))}),
        ("targets outside", {"targets": [[1, 1]]}),
        ("layouts wrong shape", {"layouts": np.zeros((1, 4, 2))}),
        ("dead not bool", {"dead": np.zeros((1, 3))}),
    ]:

        def run(root, kwargs=kwargs):
            args = {"targets": [[0.05, 0.0]], **kwargs}
            run_episodes(p.with_episode(0.1), baseline_policy(p), args.pop("targets"), **args)

        c.append(Case(f"run_episodes {label}", run, api=True))
    for label, targets in [
        ("a string", "0.1, 0.2"),
        ("ragged", [[0.1, 0.0], [0.1]]),
        ("dicts", [{"x": 0}]),
        ("huge", [[10**400, 0]]),
    ]:
        c.append(Case(f"check_targets {label}", lambda root, t=targets: check_targets(p, t), api=True))
    for label, kwargs in [
        ("population 3", {"population": 3}),
        ("rate nan", {"mutation_rate": math.nan}),
        ("robots True", {"robots": True}),
        ("scenarios 2.5", {"scenarios": 2.5}),
        ("shared 1", {"shared": 1}),
    ]:
        c.append(Case(f"GAConfig {label}", lambda root, k=kwargs: gfs.GAConfig(**k), api=True))
    for label, kwargs in [
        ("alpha 0", {"alpha": 0}),
        ("episodes 1.5", {"episodes": 1.5}),
        ("slew -1", {"slew": -1}),
        ("offsets empty", {"volt_offsets": ()}),
        ("edges strings", {"rho_edges_m": ("a",)}),
        ("gamma nan", {"gamma": math.nan}),
        ("seed True", {"seed": True}),
    ]:
        c.append(Case(f"QConfig {label}", lambda root, k=kwargs: qlearning.QConfig(**k), api=True))
    c.append(
        Case(
            "gfs.train with parameters of another team",
            lambda root: gfs.train(gfs.GAConfig(robots=3), params=CableParams(n_robots=4)),
            api=True,
        )
    )
    return c


def _short_env(kind: str, **kwargs):
    """A Gymnasium / PettingZoo / batched env of 0.2 s episodes (10 control periods)."""
    from cable_mj.envs.batch import BatchEnv
    from cable_mj.envs.gymnasium import CableEnv, CableVectorEnv
    from cable_mj.envs.marl import parallel_env
    from cable_mj.physics.params import CableParams

    short = {"episode_s": 0.2, "hold_s": 0.1}
    if kind == "batch":
        return BatchEnv(CableParams(n_robots=3, **short), kwargs.pop("batch", 2), **kwargs)
    maker = {"env": CableEnv, "vector": CableVectorEnv, "parallel": parallel_env}[kind]
    return maker(**short, **kwargs)


def _ran_out(env, action) -> None:
    """Step a single env to the end of its episode, then once more."""
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.step(action)


def _pz_after_end(actions) -> None:
    par = _short_env("parallel")
    par.reset(seed=0)
    while par.agents:
        par.step({a: [1.9] for a in par.agents})
    par.step(actions)


def _pz_step(actions) -> None:
    par = _short_env("parallel")
    par.reset(seed=0)
    par.step(actions)


def rl_api_cases() -> list[Case]:
    """The RL-facing APIs (BatchEnv, Gymnasium, PettingZoo, PPO) on what they cannot mean."""
    from cable_mj.envs.marl import MultiAgentVectorEnv
    from cable_mj.methods.ppo import actor
    from cable_mj.methods.ppo import learner as ppo
    from cable_mj.physics.params import CableParams

    def batch_step(volts, reset=True, batch=2):
        def run(root):
            env = _short_env("batch", batch=batch)
            if reset:
                env.reset([[0.05, 0.0]] * batch)
            env.step(volts)

        return run

    def vector_step(actions, num_envs=4, **kwargs):
        def run(root):
            envs = _short_env("vector", num_envs=num_envs, **kwargs)
            envs.reset(seed=0)
            envs.step(actions)

        return run

    def env_step(action):
        def run(root):
            env = _short_env("env")
            env.reset(seed=0)
            env.step(action)

        return run

    three = [1.9, 1.9, 1.9]
    cases = [
        ("BatchEnv step before reset", batch_step(np.zeros((2, 3)), reset=False)),
        ("BatchEnv episodes before reset", lambda root: _short_env("batch").episodes()),
        ("BatchEnv step shape (1,) for 3 robots", batch_step(np.zeros(1))),
        ("BatchEnv step shape (3,) for 2 envs", batch_step(np.zeros(3))),
        ("BatchEnv step a scalar", batch_step(1.9)),
        ("BatchEnv step strings", batch_step(np.full((2, 3), "1.9"))),
        ("BatchEnv step booleans", batch_step(np.ones((2, 3), bool))),
        ("BatchEnv step objects", batch_step(np.full((2, 3), None))),
        ("BatchEnv step NaN", batch_step(np.full((2, 3), np.nan))),
        ("BatchEnv step transposed", batch_step(np.zeros((3, 2)))),
        ("BatchEnv batch 10^8", lambda root: _short_env("batch", batch=10**8)),
        ("BatchEnv batch 2.9", lambda root: _short_env("batch", batch=2.9)),
        ("BatchEnv recording 10^7 episodes", lambda root: _short_env("batch", batch=10**7, record=True)),
        ("BatchEnv retarget NaN", lambda root: _retarget([[np.nan, 0.0]] * 2)),
        ("BatchEnv retarget far away", lambda root: _retarget([[5.0, 5.0]] * 2)),
        ("BatchEnv retarget wrong shape", lambda root: _retarget([0.0, 0.0, 0.0])),
        ("CableEnv step before reset", lambda root: _short_env("env").step(three)),
        ("CableEnv step after truncation", lambda root: _ran_out(_short_env("env"), three)),
        ("CableEnv step shape (1,)", env_step([1.9])),
        ("CableEnv step shape (4,)", env_step([1.9] * 4)),
        ("CableEnv step strings", env_step(["1", "2", "3"])),
        ("CableEnv step NaN", env_step([np.nan] * 3)),
        ("CableEnv reset seed -1", lambda root: _short_env("env").reset(seed=-1)),
        ("CableEnv reset seed 1.5", lambda root: _short_env("env").reset(seed=1.5)),
        ("CableEnv reset seed True", lambda root: _short_env("env").reset(seed=True)),
        ("CableEnv reset seed '3'", lambda root: _short_env("env").reset(seed="3")),
        ("CableEnv render width 0", lambda root: _short_env("env", render_mode="rgb_array", width=0)),
        ("CableEnv render height -5", lambda root: _short_env("env", render_mode="rgb_array", height=-5)),
        ("CableEnv render width 1.5", lambda root: _short_env("env", render_mode="rgb_array", width=1.5)),
        ("CableEnv render width 10^6", lambda root: _short_env("env", render_mode="rgb_array", width=10**6)),
        ("CableEnv max_voltage=1e300", lambda root: _short_env("env", max_voltage=1e300)),
        ("CableEnv rho_scale=1e-300", lambda root: _short_env("env", rho_scale=1e-300)),
        ("CableEnv an unknown option", lambda root: _short_env("env", colour="red")),
        ("CableVectorEnv num_envs 2.9", lambda root: _short_env("vector", num_envs=2.9)),
        ("CableVectorEnv num_envs '4'", lambda root: _short_env("vector", num_envs="4")),
        ("CableVectorEnv num_envs 0", lambda root: _short_env("vector", num_envs=0)),
        ("CableVectorEnv num_envs True", lambda root: _short_env("vector", num_envs=True)),
        ("CableVectorEnv num_envs 10^9", lambda root: _short_env("vector", num_envs=10**9)),
        ("CableVectorEnv step shape (3,) for 4 envs", vector_step(np.zeros(3))),
        ("CableVectorEnv step shape (1, 3) for 4 envs", vector_step(np.zeros((1, 3)))),
        ("CableVectorEnv step strings", vector_step(np.full((4, 3), "2"))),
        ("CableVectorEnv step before reset", lambda root: _short_env("vector", num_envs=2).step(np.zeros((2, 3)))),
        ("CableVectorEnv reset seed -1", lambda root: _short_env("vector", num_envs=2).reset(seed=-1)),
        (
            "CableVectorEnv reset_mask of ints",
            lambda root: _short_env("vector", num_envs=2).reset(options={"reset_mask": np.ones(2, int)}),
        ),
        ("CableVectorEnv step after the end (autoreset Disabled)", lambda root: _vector_ran_out()),
        ("MultiAgentVectorEnv step shape (4,) for 3 agents x 2 envs", lambda root: _marl_step(np.zeros(4))),
        (
            "PettingZoo step before reset",
            lambda root: _short_env("parallel").step({f"robot_{i}": [0.0] for i in range(3)}),
        ),
        ("PettingZoo {} after the end", lambda root: _pz_after_end({})),
        ("PettingZoo actions after the end", lambda root: _pz_after_end({f"robot_{i}": [0.0] for i in range(3)})),
        ("PettingZoo empty arrays", lambda root: _pz_step({f"robot_{i}": np.zeros(0) for i in range(3)})),
        ("PettingZoo two values per agent", lambda root: _pz_step({f"robot_{i}": [0.0, 1.0] for i in range(3)})),
        (
            "PettingZoo an unknown agent",
            lambda root: _pz_step({**{f"robot_{i}": [0.0] for i in range(3)}, "robot_9": [0.0]}),
        ),
        ("PettingZoo a list, not a dict", lambda root: _pz_step([[0.0]] * 3)),
        ("PettingZoo a string action", lambda root: _pz_step({f"robot_{i}": "1" for i in range(3)})),
        ("PettingZoo a NaN action", lambda root: _pz_step({f"robot_{i}": [np.nan] for i in range(3)})),
    ]
    for label, kwargs in [
        ("max_grad_norm -1", {"max_grad_norm": -1.0}),
        ("smooth_coef -5", {"smooth_coef": -5.0}),
        ("hidden (-3,)", {"hidden": (-3,)}),
        ("hidden 64", {"hidden": 64}),
        ("hidden (2.5,)", {"hidden": (2.5,)}),
        ("vf_coef NaN", {"vf_coef": math.nan}),
        ("lr NaN", {"lr": math.nan}),
        ("gamma NaN", {"gamma": math.nan}),
        ("num_envs 2.9", {"num_envs": 2.9}),
        ("num_envs '4'", {"num_envs": "4"}),
        ("num_envs True", {"num_envs": True}),
        ("robots (2.9,)", {"robots": (3.9,)}),
        ("robots 3", {"robots": 3}),
        ("robots '3'", {"robots": "3"}),
        ("seed 1.5", {"seed": 1.5}),
        ("physics unknown", {"physics": (("colour", 1.0),)}),
        ("physics not pairs", {"physics": (1, 2)}),
        ("physics stiffness NaN", {"physics": (("stiffness", math.nan),)}),
        ("physics fixed by the task", {"task": "reach-fast", "physics": (("noload_speed", 1.0),)}),
        ("init_log_std 50", {"init_log_std": 50.0}),
        ("break_penalty inf", {"break_penalty": math.inf}),
    ]:
        cases.append((f"PPOConfig {label}", lambda root, k=kwargs: ppo.PPOConfig(**k)))
    cases.append(("PPO load_checkpoint of a pickle that plants a file", lambda root: _load_planted(root)))
    cases.append(
        (
            "PPOController NaN bias",
            lambda root: actor.PPOController({"layers": [{"w": [[0.0]] * 4, "b": [math.nan]}]}, CableParams()),
        )
    )
    _ = MultiAgentVectorEnv
    return [Case(name, run, api=True, check=no_marker) for name, run in cases]


def _retarget(targets) -> None:
    env = _short_env("batch")
    env.reset([[0.05, 0.0]] * 2)
    env.retarget(targets)


def _vector_ran_out() -> None:
    envs = _short_env("vector", num_envs=2, autoreset_mode="Disabled")
    envs.reset(seed=0)
    for _ in range(11):
        envs.step(np.full((2, 3), 1.9))


def _marl_step(actions) -> None:
    from cable_mj.envs.marl import MultiAgentVectorEnv

    env = MultiAgentVectorEnv(num_envs=2, n_robots=3, episode_s=0.2, hold_s=0.1)
    env.reset(seed=0)
    env.step(actions)


def _load_planted(root: Path) -> None:
    """``ppo.load_checkpoint`` on a raw pickle, a torch file and an npz of objects: each must be refused."""
    from cable_mj.methods.ppo import learner as ppo

    cfg = ppo.PPOConfig(num_envs=8, num_steps=8, minibatch_size=64, val_targets=1)
    agent = ppo.Agent(cfg)
    optimiser = __import__("torch").optim.Adam(agent.parameters())
    for kind in ("pickle", "torch", "npz"):
        (root / f"{kind}.ckpt").write_bytes(pickled_file(kind)(root))
        try:
            ppo.load_checkpoint(root / f"{kind}.ckpt", cfg, agent, optimiser)
        except CableMJError:
            continue
        return  # loaded: counted as silent
    raise CableMJError("every planted checkpoint refused")


def all_cases() -> list[Case]:
    return cli_cases() + api_cases() + rl_api_cases()


def run_all(cases: list[Case] | None = None) -> list[tuple[Case, str, str]]:
    results = []
    for case in cases or all_cases():
        with tempfile.TemporaryDirectory() as tmp:
            results.append((case, *run_case(case, Path(tmp))))
    return results


def counts(results) -> dict[str, int]:
    tally = {"tried": len(results), "clean": 0, "traceback": 0, "silent": 0, "lost": 0, "wrong": 0}
    for _, outcome, _ in results:
        tally[outcome] += 1
    return tally


if __name__ == "__main__":
    results = run_all()
    for case, outcome, detail in results:
        if outcome != "clean" or "-v" in sys.argv:
            print(f"{outcome:9} {'API' if case.api else 'CLI'} {case.name}: {detail}")
    cli_n = sum(not case.api for case, _, _ in results)
    print(
        f"{cli_n} CLI + {len(results) - cli_n} API cases: " + ", ".join(f"{k} {v}" for k, v in counts(results).items())
    )
