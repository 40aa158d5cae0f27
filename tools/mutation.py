"""Mutation testing (cosmic-ray) of the code the study's numbers rest on: ``make mutation``.

Each target is a module, the functions in it whose mutants count, and the fast tests that
should kill them. cosmic-ray rewrites the module on disk for every mutant, so the run works on
a copy of the repository (an interrupted run never leaves a mutant in the tree). Numba
recompiles a module's kernels when its file changes, but not the kernels of other modules that
inlined them: the rollout kernels inline the twin's step, so mutants of twin.py run with a fresh
numba cache each (slow: every kernel compiles again).

    python tools/mutation.py                  # every target
    python tools/mutation.py observations     # some of them

Prints, per target, killed / survived / timed out and the score (killed share), then each
survivor (line, operator) so a missing test can be written. Not part of ``make test``.
"""

from __future__ import annotations

import argparse
import ast
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


#: name -> (module, functions whose mutants count (None: all), tests, fresh numba cache per mutant)
TARGETS = {
    "observations": (
        "src/cable_mj/envs/observations.py",
        None,
        ["tests/test_science.py", "tests/test_suite.py", "tests/test_gfs.py"],
        False,
    ),
    # the per-step scoring and the motor command (kernels.py), the figures made of them (batch.py),
    # the report (rollout.py)
    "metrics": (
        "src/cable_mj/physics/kernels.py",
        ("_score", "score_steps", "score_block", "command", "_power"),
        ["tests/test_science.py", "tests/test_batch.py", "tests/test_rollout.py"],
        False,
    ),
    "episodes": (
        "src/cable_mj/envs/batch.py",
        ("episodes", "progress_reward", "step", "reset", "_delayed"),
        ["tests/test_science.py", "tests/test_batch.py", "tests/test_rollout.py"],
        False,
    ),
    "report": (
        "src/cable_mj/envs/rollout.py",
        ("summarize", "_stat", "dead_mask", "_check_shape"),
        ["tests/test_science.py", "tests/test_rollout.py"],
        False,
    ),
    # every kernel lives in kernels.py, so a mutant there invalidates its own numba cache
    "physics": (
        "src/cable_mj/physics/kernels.py",
        ("_tension", "_reel_force", "_limit_acceleration", "_advance_chunk", "accelerations", "geometry"),
        ["tests/test_physics.py", "tests/test_science.py"],
        False,
    ),
    "constants": (
        "src/cable_mj/physics/twin.py",
        ("pack_constants", "cable_lengths"),
        ["tests/test_physics.py", "tests/test_science.py", "tests/test_batch.py"],
        False,
    ),
    "ga": (
        "src/cable_mj/methods/gfs/ga.py",
        ("tournament", "crossover", "mutate", "next_generation", "final_pick", "knowledge_seed", "make_scenarios"),
        ["tests/test_gfs.py", "tests/test_science.py"],
        False,
    ),
    "qlearning": (
        "src/cable_mj/methods/qlearn/learner.py",
        (
            "q_update",
            "bin_edges",
            "state_index",
            "volt_levels",
            "greedy",
            "hold_first",
            "epsilon",
            "explore",
            "run_batch",
            "greedy_table",
            "dataset",
        ),
        ["tests/test_qlearning.py", "tests/test_science.py"],
        False,
    ),
}
COPIED = ("src", "tests", "controllers", "renders", "models", "pyproject.toml", "README.md")


def run_tests(tests: list[str], fresh_cache: bool) -> int:
    """The test command cosmic-ray runs for each mutant (this script, re-entered)."""
    env = dict(os.environ, PYTHONPATH=str(Path.cwd() / "src"))
    with tempfile.TemporaryDirectory() as cache:
        if fresh_cache:
            env["NUMBA_CACHE_DIR"] = cache
        return subprocess.call(
            [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )


def annotation_spans(path: Path) -> list[tuple[int, int, int, int]]:
    """(line, column) positions inside type annotations: never evaluated (``from __future__
    import annotations``), so mutating them gives equivalent mutants only."""
    spans = []
    for node in ast.walk(ast.parse(path.read_text())):
        found = [node.returns] if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else []
        if isinstance(node, ast.arg):
            found = [node.annotation]
        elif isinstance(node, ast.AnnAssign):
            found = [node.annotation]
        spans += [(a.lineno, a.col_offset, a.end_lineno, a.end_col_offset) for a in found if a is not None]
    return spans


def in_annotation(spans, position: tuple[int, int]) -> bool:
    return any((l0, c0) <= tuple(position) < (l1, c1) for l0, c0, l1, c1 in spans)


def mutate(name: str, work: Path, timeout: float) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult

    module, functions, tests, fresh = TARGETS[name]
    config, session = work / f"{name}.toml", work / f"{name}.sqlite"
    command = " ".join(
        [sys.executable, str(Path(__file__).resolve()), "--run-tests", *(["--fresh-cache"] if fresh else []), *tests]
    )
    config.write_text(
        f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = {timeout}\nexcluded-modules = []\n'
        f'test-command = {command!r}\n\n[cosmic-ray.distributor]\nname = "local"\n'
    )
    cosmic = [sys.executable, "-m", "cosmic_ray.cli"]
    subprocess.run([*cosmic, "init", str(config), str(session), "--force"], cwd=work, check=True)
    annotations = annotation_spans(work / module)
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item in list(db.pending_work_items):
            spec = item.mutations[0]
            if (functions is not None and spec.definition_name not in functions) or in_annotation(
                annotations, spec.start_pos
            ):
                db.set_result(item.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output="not a target"))
    subprocess.run([*cosmic, "exec", str(config), str(session)], cwd=work, check=True)
    tally = {"killed": 0, "survived": 0, "timeout": 0, "survivors": []}
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            spec = item.mutations[0]
            if result.test_outcome == TestOutcome.SURVIVED:
                tally["survived"] += 1
                tally["survivors"].append(
                    f"{module}:{spec.start_pos[0]} {spec.definition_name}: {spec.operator_name} #{spec.occurrence}"
                )
            elif result.output == "timeout":
                tally["timeout"] += 1
            else:
                tally["killed"] += 1
    return tally


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("targets", nargs="*", metavar="TARGET", help=f"some of {', '.join(TARGETS)} (default: all)")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per mutant's tests")
    parser.add_argument("--run-tests", nargs="+", metavar="TEST", help=argparse.SUPPRESS)
    parser.add_argument("--fresh-cache", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.run_tests:
        return run_tests(args.run_tests, args.fresh_cache)
    unknown = set(args.targets) - set(TARGETS)
    if unknown:
        parser.error(f"unknown target(s) {', '.join(sorted(unknown))}; choose from {', '.join(TARGETS)}")
    with tempfile.TemporaryDirectory(prefix="cable_mj-mutation-") as tmp:
        work = Path(tmp)
        for entry in COPIED:
            (shutil.copytree if (ROOT / entry).is_dir() else shutil.copy)(ROOT / entry, work / entry)
        for name in args.targets or TARGETS:
            t = mutate(name, work, args.timeout)
            total = t["killed"] + t["survived"] + t["timeout"]
            score = (t["killed"] + t["timeout"]) / total if total else float("nan")
            print(
                f"{name}: {total} mutants, {t['killed']} killed, {t['timeout']} timed out, {t['survived']} survived: "
                f"score {100 * score:.1f}%",
                flush=True,
            )
            for survivor in t["survivors"]:
                print(f"  survived: {survivor}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
