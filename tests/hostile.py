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
from pathlib import Path
from typing import Callable

import numpy as np

from cable_mj import cli, controller_io, gl
from cable_mj.errors import CableMJError
from cable_mj.outputs import TEMP_INFIX

SHIPPED = controller_io.SHIPPED_DIR
TARGETS = [[0.05, 0.02], [0.0, -0.05]]
SHORT = ["--set", "episode_s=0.2", "--set", "hold_s=0.1"]


@dataclasses.dataclass
class Case:
    name: str
    run: Callable[[Path], object]  # CLI: returns argv; API: a callable that should raise CableMJError
    expect: str = "error"          # or "ok"
    setup: Callable[[Path], None] | None = None
    check: Callable[[Path, str, str], bool] | None = None  # (sandbox, stdout, stderr) -> result right?
    api: bool = False
    env: dict | None = None


def _digest(root: Path) -> dict[str, str]:
    if not root.exists():
        return {}
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(root.rglob("*")) if not p.is_fifo()}


def _sandbox(root: Path) -> None:
    (root / "t.json").write_text(json.dumps(TARGETS))
    (root / "existing.json").write_text("a result someone kept\n")
    (root / "d").mkdir()
    (root / "f").write_text("a file")
    for name in ("gfs3.json", "qlearn3.json", "qlearn3.table.npz", "gfs-shared.json"):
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
        return ["evaluate", "--method", method, "--robots", robots, "--backend", "twin", "--targets",
                root / "t.json", *(SHORT if short else []), *extra]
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
    return write(name, lambda root: (root / source).read_bytes()[:int(len((root / source).read_bytes()) * fraction)])


def cli_cases() -> list[Case]:
    c: list[Case] = []
    add = c.append
    # team and options
    for robots in ("2", "0", "-1", "101", "100000", "x", "3.5", ""):
        add(Case(f"evaluate --robots {robots!r}", evaluate(robots=robots)))
    for extra in (["--disable-robot", "3"], ["--disable-robot", "-1"], ["--threads", "0"], ["--threads", "99"],
                  ["--threads", "-3"], ["--backend", "bullet"], ["--method", "sac"]):
        add(Case(f"evaluate {' '.join(extra)}", evaluate(*extra)))
    # targets files
    bad_targets = {"missing": None, "a directory": "DIR", "not UTF-8": b"\xff\xfe[[0,0]]", "empty": b"",
                   "nested 100000 deep": "[" * 100000, "an object": "{}", "an empty list": "[]",
                   "triples": "[[0.1, 0.0, 0.0]]", "booleans": "[[true, false]]", "strings": '[["0.1", "0"]]',
                   "NaN": "[[NaN, 0.0]]", "outside the workspace": "[[0.45, 0.3]]", "1e400": "[[1e400, 0]]",
                   "a huge integer": "[[" + "9" * 500 + ", 0]]", "ragged": "[[0.1, 0.0], [0.1]]",
                   "null": "null", "a number": "3"}
    for label, content in bad_targets.items():
        def argv(root, label=label):
            return ["evaluate", "--method", "baseline", "--robots", "3", "--backend", "twin", "--targets",
                    root / ("d" if label == "a directory" else "bad_targets.json"), *SHORT]
        setup = None if content in (None, "DIR") else write("bad_targets.json", content)
        add(Case(f"evaluate --targets {label}", argv, setup=setup))
    # controller files
    def ctrl(name, method="gfs"):
        return lambda root: ["evaluate", "--method", method, "--robots", "3", "--backend", "twin", "--targets",
                             root / "t.json", "--controller", root / name, *SHORT]
    add(Case("--controller missing", ctrl("nope.json")))
    add(Case("--controller a directory", ctrl("d")))
    add(Case("--controller not UTF-8", ctrl("c.json"), setup=write("c.json", b"\x80\x81")))
    add(Case("--controller random bytes", ctrl("c.json"), setup=write("c.json", os.urandom(300))))
    add(Case("--controller nested deep", ctrl("c.json"), setup=write("c.json", "{\"a\":" * 50000)))
    add(Case("--controller empty", ctrl("c.json"), setup=write("c.json", "")))
    add(Case("--controller truncated gfs", ctrl("c.json"), setup=_truncate("gfs3.json", "c.json", 0.5)))
    add(Case("--controller truncated qlearn", ctrl("c.json", "qlearn"), setup=_truncate("qlearn3.json", "c.json", 0.7)))
    add(Case("--controller of another kind", ctrl("qlearn3.json", "gfs")))
    add(Case("--controller for 5 robots", lambda root: evaluate("--controller", SHIPPED / "gfs5.json",
                                                                 method="gfs")(root)))
    for label, path, value in [("schema version 99", ["schema_version"], 99), ("schema missing", ["schema"], None),
                               ("schema version true", ["schema_version"], True),
                               ("n_robots 2.5", ["n_robots"], 2.5), ("metadata a list", ["metadata"], []),
                               ("controller a list", ["controller"], []),
                               ("frame unknown", ["controller", "frame"], "polar"),
                               ("frame a list", ["controller", "frame"], ["world"]),
                               ("systems missing", ["controller", "systems"], None),
                               ("two systems", ["controller", "systems"], [{}, {}]),
                               ("a system that is a number", ["controller", "systems", 0], 7),
                               ("rule text", ["controller", "systems", 0, "rules", 3], "rho=mf9 -> out1"),
                               ("rule out of range", ["controller", "systems", 0, "rules", 0],
                                "rho=mf1 & phi=mf1 & vx=mf1 & vy=mf1 -> out6"),
                               ("triangle of booleans", ["controller", "systems", 0, "output", "out1"],
                                [True, False, True]),
                               ("triangle NaN", ["controller", "systems", 0, "output", "out1"], [float("nan"), 0, 1]),
                               ("triangle inf", ["controller", "systems", 1, "inputs", "rho", "mf2"],
                                [-0.1, 0.0, float("inf")]),
                               ("inputs missing", ["controller", "systems", 2, "inputs"], None)]:
        add(Case(f"gfs controller: {label}", ctrl("c.json"), setup=edit_json("gfs3.json", "c.json", _set(path, value))))
    for label, path, value in [("NaN weight", ["controller", "robots", 0, "w1", 0, 0], float("nan")),
                               ("inf bias", ["controller", "robots", 1, "b2"], float("inf")),
                               ("weights of strings", ["controller", "robots", 0, "w2"], ["a"] * 30),
                               ("w1 ragged", ["controller", "robots", 0, "w1", 1], [0.1]),
                               ("b2 a list", ["controller", "robots", 0, "b2"], [1, 2]),
                               ("a network missing", ["controller", "robots"], [{}])]:
        add(Case(f"qlearn controller: {label}", ctrl("c.json", "qlearn"),
                 setup=edit_json("qlearn3.json", "c.json", _set(path, value))))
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
    add(Case("v1 table truncated", ctrl("c.json", "qlearn-table"),
             setup=v1_pair(lambda root: (root / "qlearn3.table.npz").read_bytes()[:200])))
    add(Case("v1 table empty", ctrl("c.json", "qlearn-table"), setup=v1_pair(lambda root: b"")))
    add(Case("v1 table missing", ctrl("gfs3.json", "qlearn-table")))
    add(Case("v1 table actions out of range", ctrl("c.json", "qlearn-table"),
             setup=v1_pair(npz(actions=np.full((3, 405), 9, np.int8), config=np.array(json.dumps(config))))))
    add(Case("v1 table of another run", ctrl("c.json", "qlearn-table"),
             setup=v1_pair(npz(actions=np.zeros((3, 405), np.int8), config=np.array(json.dumps({**config, "seed": 7}))))))
    add(Case("v1 table wrong shape", ctrl("c.json", "qlearn-table"),
             setup=v1_pair(npz(actions=np.zeros((3, 7), np.int8), config=np.array(json.dumps(config))))))
    add(Case("v1 table without config", ctrl("c.json", "qlearn-table"), setup=v1_pair(npz(actions=np.zeros(3)))))
    add(Case("v1 table is a pickle", ctrl("c.json", "qlearn-table"),
             setup=v1_pair(npz(actions=np.array([{}], dtype=object), config=np.array("{}")))))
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
    add(Case("v2 table bad settings", ctrl("c.json", "qlearn-table"),
             setup=edit_json("qlearn3.json", "c.json", lambda d: d.update(v2, metadata={"config": {"alpha": 5}}))))
    # --set
    for item in ("stiffness=True", "stiffness=nan", "stiffness=-1", "mass=0", "hold_s=-1", "hold_s=nan",
                 "hold_s=30", "hold_s=0.0005", "reel_max=0.01", "reel_max=1.0", "episode_s=0.01", "episode_s=0.021",
                 "episode_s=inf", "timestep=0.002", "control_period=0.0215", "table_damping=-1",
                 "arrival_radius=0", "workspace_scale=2", "break_length=1.2", "initial_cable_length=0.9",
                 "radius=0.01", "radius=2", "n_robots=5", "colour=red", "stiffness", "=3", "mass=1e400",
                 "robot_positions=[[0,0.5],[0,0.5],[0.4,-0.3]]", "robot_positions=[[0,0.5],[0.001,-0.5],[0.002,0.0]]",
                 "robot_positions=[[0,0.5],[-0.4,-0.3],[0.4,-0.3],[0,0]]",
                 "robot_positions=[[1,0],[2,0],[3,0]]", "robot_positions=not json", "robot_positions=[1,2,3]",
                 "robot_positions=[[true,0],[0,1],[1,1]]"):
        add(Case(f"--set {item}", evaluate("--set", item)))
    # outputs
    for label, path in [("a directory", "d"), ("under a file", "f/x.json"), ("empty", ""), ("/proc", "/proc/version"),
                        ("a NUL byte", "a\x00b.json"), ("in a process's /proc", "/proc/1/x.json")]:
        add(Case(f"evaluate --json {label}", evaluate("--json", path)))
    add(Case("evaluate --json /dev/full (after the compute)", evaluate("--json", "/dev/full"),
             check=lambda root, out, err: "succeed" in out and "nothing was written" in err))
    add(Case("evaluate --json /dev/null", evaluate("--json", "/dev/null"), expect="ok",
             check=lambda root, out, err: os.path.exists("/dev/null") and not os.path.isfile("/dev/null")))
    add(Case("evaluate --json a new nested path", evaluate("--json", "a/b/c.json"), expect="ok",
             check=lambda root, out, err: json.loads((root / "a/b/c.json").read_text())["n"] == 2))

    def linked(root):
        (root / "real.json").write_text("old")
        (root / "link.json").symlink_to("real.json")
    add(Case("evaluate --json a symlink", evaluate("--json", "link.json"), expect="ok", setup=linked,
             check=lambda root, out, err: (root / "link.json").is_symlink()
             and json.loads((root / "real.json").read_text())["n"] == 2))
    add(Case("evaluate --set an irregular layout", evaluate("--set", "robot_positions=[[0,0.5],[-0.4,-0.3],[0.4,-0.3]]",
                                                             "--json", "s.json"), expect="ok",
             check=lambda root, out, err: json.loads((root / "s.json").read_text())["params"]["robot_positions"]
             == [[0, 0.5], [-0.4, -0.3], [0.4, -0.3]]))
    add(Case("evaluate --set recorded", evaluate("--set", "stiffness=80", "--json", "s.json"), expect="ok",
             check=lambda root, out, err: json.loads((root / "s.json").read_text())["params"]["stiffness"] == 80))
    add(Case("evaluate a version-1 shipped controller", evaluate(method="qlearn-table"), expect="ok"))
    # training
    def train(method, *extra):
        return lambda root: ["train", method, "--robots", "3", *extra]
    for extra in (["--population", "1"], ["--generations", "0"], ["--mutation-rate", "2"], ["--crossover-rate", "nan"],
                  ["--seed", "-1"], ["--elite", "-1"], ["--scenarios", "0"], ["--tournament", "0"],
                  ["--seeded-fraction", "1.5"], ["--out", "d"], ["--out", "x.txt"], ["--out", "f/x.json"],
                  ["--checkpoint", "d"], ["--threads", "0"], ["--threads", "99"], ["--set", "mass=-1"],
                  ["--robots", "2"], ["--resume", "--out", "r.json"], ["--population", "x"]):
        add(Case(f"train gfs {' '.join(extra)}", train("gfs", *extra)))
    for extra in (["--episodes", "0"], ["--alpha", "2"], ["--gamma", "1"], ["--variant", "double"], ["--slew", "0"],
                  ["--rho-edges-m", "-1"], ["--rho-edges-m", "0.1", "0.05"], ["--volt-offsets", "nan"],
                  ["--eps-start", "1.5"], ["--val-fraction", "1"], ["--lr", "0"], ["--frame", "polar"],
                  ["--batch", "0"], ["--out", "d"], ["--resume", "--out", "r.json"]):
        add(Case(f"train qlearn {' '.join(extra)}", train("qlearn", *extra)))
    for label, content in [("empty", b""), ("truncated", b"PK\x03\x04" + b"\0" * 30), ("not a zip", b"hello"),
                           ("a directory", None)]:
        def setup(root, content=content):
            if content is None:
                (root / "r.ckpt.npz").mkdir()
            else:
                (root / "r.ckpt.npz").write_bytes(content)
        for method in ("gfs", "qlearn"):
            add(Case(f"train {method} --resume from a checkpoint: {label}",
                     train(method, "--resume", "--out", "r.json"), setup=setup))
    add(Case("train gfs --resume from a checkpoint of other settings",
             train("gfs", "--resume", "--out", "r.json", "--population", "5", "--scenarios", "1", "--validation",
                   "1", "--generations", "1", "--set", "episode_s=0.2", "--set", "hold_s=0.1"),
             setup=lambda root: cli.main(["train", "gfs", "--out", str(root / "r.json"), "--population", "4",
                                          "--scenarios", "1", "--validation", "1", "--generations", "1", "--set",
                                          "episode_s=0.2", "--set", "hold_s=0.1"]) and None))
    add(Case("train gfs writing to a full device (after the training)",
             train("gfs", "--out", "full.json", "--population", "4", "--scenarios", "1", "--validation", "1",
                   "--generations", "1", "--set", "episode_s=0.2", "--set", "hold_s=0.1"),
             setup=lambda root: (root / "full.json").symlink_to("/dev/full"),
             check=lambda root, out, err: "validation" in out and "--resume" in err and (root / "full.ckpt.npz").exists()))
    # show, render, study, build-models
    for label, argv in [("a directory", ["show", "d"]), ("missing", ["show", "nope.json"]),
                        ("a Q-learning file", ["show", "qlearn3.json"]), ("not UTF-8", ["show", "c.json"]),
                        ("--out a directory", ["show", "gfs3.json", "--out", "d"]),
                        ("--out not .png", ["show", "gfs3.json", "--out", "x.jpg"]),
                        ("--fis under a file", ["show", "gfs3.json", "--fis", "f"])]:
        add(Case(f"show {label}", lambda root, argv=argv: argv, setup=write("c.json", b"\xff")))
    for label, extra in [("--fps 0", ["--fps", "0"]), ("--width 15", ["--width", "15"]), ("--out .avi", ["--out", "x.avi"]),
                         ("--out a directory", ["--out", "d"]), ("--target outside", ["--target", "0.45", "0.3"]),
                         ("--target nan", ["--target", "nan", "0"]), ("--seconds 0.01", ["--seconds", "0.01"]),
                         ("--seconds -1", ["--seconds", "-1"]), ("--seconds inf", ["--seconds", "inf"]),
                         ("--method sac", ["--method", "sac"])]:
        add(Case(f"render {label}", lambda root, extra=extra: ["render", "--target", "0", "0", "--out", "v.mp4",
                                                                 "--seconds", "0.1", *extra]))
    add(Case("render with MUJOCO_GL=bogus", lambda root: ["render", "--target", "0", "0", "--out", "v.mp4",
                                                          "--seconds", "0.1"],
             setup=lambda root: setattr(gl, "REJECTED", "bogus")))
    add(Case("render with MUJOCO_GL=off", lambda root: ["render", "--target", "0", "0", "--out", "v.mp4"],
             env={"MUJOCO_GL": "off"}))
    for label, out in [("a file", "f"), ("a directory of other files", "."), ("someone's directory", "mine")]:
        def setup(root):
            (root / "mine").mkdir()
            (root / "mine" / "thesis.tex").write_text("precious")
        add(Case(f"study --out {label}", lambda root, out=out: ["study", "--quick", "--out", out], setup=setup))
    add(Case("build-models --out a file", lambda root: ["build-models", "--out", "f"]))
    add(Case("train nothing", lambda root: ["train"]))
    add(Case("no command", lambda root: []))
    return c


# -- the Python API -------------------------------------------------------------------------------------

BAD_VALUES = (float("nan"), float("inf"), -1.0, 0.0, True, "1", None, [1.0])
#: (field, value) pairs of BAD_VALUES that are valid parameters.
VALID = {("table_damping", 0.0), ("hold_s", 0.0), ("robot_positions", None)}


def api_cases() -> list[Case]:
    from cable_mj import gfs, qlearning
    from cable_mj.params import CableParams
    from cable_mj.policy import baseline_policy
    from cable_mj.rollout import run_episodes
    from cable_mj.scenarios import check_targets

    c = []
    for f in dataclasses.fields(CableParams):
        for value in BAD_VALUES:
            if not any(f.name == k and value is v or (f.name, value) == (k, v) for k, v in VALID):
                c.append(Case(f"CableParams({f.name}={value!r})", lambda root, k=f.name, v=value: CableParams(**{k: v}),
                              api=True))
    p = CableParams()
    for label, kwargs in [("threads=0", {"threads": 0}), ("threads=1.5", {"threads": 1.5}),
                          ("backend='x'", {"backend": "x"}), ("targets NaN", {"targets": [[math.nan, 0]]}),
                          ("targets empty", {"targets": np.zeros((0, 2))}), ("targets outside", {"targets": [[1, 1]]}),
                          ("layouts wrong shape", {"layouts": np.zeros((1, 4, 2))}),
                          ("dead not bool", {"dead": np.zeros((1, 3))})]:
        def run(root, kwargs=kwargs):
            args = {"targets": [[0.05, 0.0]], **kwargs}
            run_episodes(p.with_episode(0.1), baseline_policy(p), args.pop("targets"), **args)
        c.append(Case(f"run_episodes {label}", run, api=True))
    for label, targets in [("a string", "0.1, 0.2"), ("ragged", [[0.1, 0.0], [0.1]]), ("dicts", [{"x": 0}]),
                           ("huge", [[10 ** 400, 0]])]:
        c.append(Case(f"check_targets {label}", lambda root, t=targets: check_targets(p, t), api=True))
    for label, kwargs in [("population 3", {"population": 3}), ("rate nan", {"mutation_rate": math.nan}),
                          ("robots True", {"robots": True}), ("scenarios 2.5", {"scenarios": 2.5}),
                          ("shared 1", {"shared": 1})]:
        c.append(Case(f"GAConfig {label}", lambda root, k=kwargs: gfs.GAConfig(**k), api=True))
    for label, kwargs in [("alpha 0", {"alpha": 0}), ("episodes 1.5", {"episodes": 1.5}), ("slew -1", {"slew": -1}),
                          ("offsets empty", {"volt_offsets": ()}), ("edges strings", {"rho_edges_m": ("a",)}),
                          ("gamma nan", {"gamma": math.nan}), ("seed True", {"seed": True})]:
        c.append(Case(f"QConfig {label}", lambda root, k=kwargs: qlearning.QConfig(**k), api=True))
    c.append(Case("gfs.train with parameters of another team",
                  lambda root: gfs.train(gfs.GAConfig(robots=3), params=CableParams(n_robots=4)), api=True))
    return c


def all_cases() -> list[Case]:
    return cli_cases() + api_cases()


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
    print(f"{cli_n} CLI + {len(results) - cli_n} API cases: " + ", ".join(f"{k} {v}" for k, v in counts(results).items()))
