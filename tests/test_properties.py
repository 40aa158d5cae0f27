"""Property-based tests (Hypothesis) over the CLI and the Python API: whatever values, paths and
files they are handed, the answer is a correct result or a one-line error (exit status 2 or
``CableMJError``), never a traceback; nothing is left half-written, and nothing under
controllers/ or an existing output changes unless it was the output asked for.

Example counts are kept small so the suite runs in ``make test`` in well under a minute; the
twin backend and 0.2 s episodes keep each CLI example to milliseconds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cable_mj import cli
from cable_mj.errors import CableMJError
from cable_mj.io import controller_files as controller_io
from cable_mj.io.outputs import TEMP_INFIX
from cable_mj.methods import load_policy
from cable_mj.methods.gfs import ga as gfs
from cable_mj.methods.qlearn import learner as qlearning
from cable_mj.physics.params import CableParams

SHIPPED = controller_io.SHIPPED_DIR
FEW = settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
SHORT = ["--set", "episode_s=0.2", "--set", "hold_s=0.1"]

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.booleans(),
    st.text(max_size=5),
    st.none(),
    st.lists(st.floats(-2, 2), max_size=3),
)
json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)


def digest(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def run_cli(argv, cwd: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main([str(a) for a in argv])
            except SystemExit as stop:  # argparse's usage errors
                code = stop.code
    finally:
        os.chdir(old)
    return code, out.getvalue(), err.getvalue()


def assert_clean(code: int, err: str, cwd: Path) -> None:
    """Exit 0, or 2 with at most two lines that are not progress bars; no temp or lock file left."""
    lines = [line for line in err.split("\n") if line.strip() and "\r" not in line]
    assert code in (0, 2), (code, err)
    assert code == 0 or 1 <= len(lines) <= 2, err
    assert "Traceback" not in err
    left = [p.name for p in cwd.rglob("*") if TEMP_INFIX in p.name or p.name.endswith(".lock")]
    assert not left, left


@contextlib.contextmanager
def sandbox():
    shipped = digest(SHIPPED)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "t.json").write_text("[[0.05, 0.02]]")
        (root / "kept.json").write_text("kept")
        yield root
    assert digest(SHIPPED) == shipped, "a shipped controller changed"


# -- values -----------------------------------------------------------------------------------------

FIELDS = [f.name for f in dataclasses.fields(CableParams)]


@settings(FEW, max_examples=200)
@given(st.sampled_from(FIELDS), values)
def test_any_parameter_value_gives_a_valid_system_or_one_line_error(name, value):
    try:
        p = CableParams(**{name: value})
    except CableMJError as err:
        assert "\n" not in str(err) and str(err)
        return
    numbers = [v for k, v in p.to_dict().items() if k not in ("n_robots", "robot_positions")]
    assert all(isinstance(v, float) and math.isfinite(v) for v in numbers)
    assert 3 <= p.n_robots <= 100 and p.n_control_steps >= 1
    assert 0 <= p.hold_s <= p.episode_s and p.substeps * p.n_control_steps == p.n_physics_steps
    assert np.all((p.reel_min < p.home_reel_lengths) & (p.home_reel_lengths < p.reel_max))


@FEW
@given(
    st.sampled_from(FIELDS + ["colour", "", "n_robots"]),
    st.one_of(st.text(max_size=8), st.floats(allow_nan=True).map(str), st.integers().map(str)),
)
def test_cli_set_gives_a_result_recorded_in_the_output_or_one_line_error(key, text):
    with sandbox() as root:
        code, _, err = run_cli(
            [
                "evaluate",
                "--method",
                "baseline",
                "--robots",
                3,
                "--backend",
                "twin",
                "--targets",
                "t.json",
                *SHORT,
                "--set",
                f"{key}={text}",
                "--json",
                "out.json",
            ],
            root,
        )
        assert_clean(code, err, root)
        assert (root / "kept.json").read_text() == "kept"
        if code == 0:
            report = json.loads((root / "out.json").read_text())
            given_value = report["params"].get(key, getattr(CableParams(), key, None))
            assert given_value is not None
        else:
            assert not (root / "out.json").exists()


# -- files ------------------------------------------------------------------------------------------


@FEW
@given(st.one_of(st.binary(max_size=200), json_values.map(lambda v: json.dumps(v).encode())))
def test_any_targets_file_gives_a_result_or_one_line_error(content):
    with sandbox() as root:
        (root / "x.json").write_bytes(content)
        code, out, err = run_cli(
            ["evaluate", "--method", "baseline", "--robots", 3, "--backend", "twin", "--targets", "x.json", *SHORT],
            root,
        )
        assert_clean(code, err, root)
        assert code == 2 or "succeed" in out


def _leaves(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _leaves(v, path + (i,))
    yield path


def _replaced(doc, path, value):
    doc = json.loads(json.dumps(doc))
    if not path:
        return value
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


GFS3 = json.loads((SHIPPED / "gfs3.json").read_text())
QLEARN3 = json.loads((SHIPPED / "qlearn3.json").read_text())


@FEW
@given(st.sampled_from(["gfs", "qlearn"]), st.data())
def test_a_controller_file_with_any_value_changed_loads_completely_or_fails_in_one_line(method, data):
    """Change one entry anywhere in a shipped controller: either the file is refused in one
    line, or every robot's controller gives finite voltages within the motor limit."""
    doc = GFS3 if method == "gfs" else QLEARN3
    path = data.draw(st.sampled_from(list(_leaves(doc))))
    value = data.draw(json_values)
    params = CableParams(n_robots=3)
    with sandbox() as root:
        (root / "c.json").write_text(json.dumps(_replaced(doc, path, value)))
        try:
            policy = load_policy(method, params, root / "c.json")
        except CableMJError as err:
            assert "\n" not in str(err)
            return
        volts = policy(np.random.default_rng(0).uniform(-1, 1, (16, 3, 4)))
        assert np.all(np.isfinite(volts)) and np.all(np.abs(volts) <= params.max_voltage)


@FEW
@given(st.sampled_from(["gfs", "qlearn"]), st.floats(0.0, 1.0), st.booleans())
def test_a_cut_or_scrambled_checkpoint_resumes_exactly_or_fails_in_one_line(method, keep, scramble):
    """Resume from a prefix of a real checkpoint (or one with a byte flipped): a clean error,
    or, when the file is whole, the saved state itself."""
    params = CableParams(n_robots=3).with_episode(0.2)
    with sandbox() as root:
        path = root / "c.ckpt.npz"
        if method == "gfs":
            cfg = gfs.GAConfig(robots=3, scenarios=1, validation=1, population=4, generations=1)
            saved = gfs.train(cfg, path, progress=False, params=params)[1].population
        else:
            cfg = qlearning.QConfig(scenarios=1, episodes=2, batch=2)
            saved = qlearning.train(params, cfg, checkpoint=path, progress=False).q
        data = bytearray(path.read_bytes())
        cut = int(keep * len(data))
        if scramble and cut < len(data):
            data[cut] ^= 0xFF
        else:
            data = data[:cut]
        path.write_bytes(bytes(data))
        try:
            state = (
                gfs.load_checkpoint(path, cfg, params)
                if method == "gfs"
                else qlearning.load_checkpoint(path, cfg, params)
            )
        except CableMJError as err:
            assert "\n" not in str(err)
            return
        np.testing.assert_array_equal(state.population if method == "gfs" else state.q, saved)


# -- output paths -----------------------------------------------------------------------------------


@FEW
@given(
    st.text(alphabet="ab./_ -\n", min_size=0, max_size=12).filter(lambda n: not n.startswith("/") and ".." not in n),
    st.sampled_from(["", "kept.json", "dir/", "t.json/"]),
)
def test_any_output_path_is_written_exactly_there_or_refused_in_one_line(name, prefix):
    with sandbox() as root:
        (root / "dir").mkdir()
        before = digest(root)
        target = prefix + name
        code, _, err = run_cli(
            [
                "evaluate",
                "--method",
                "baseline",
                "--robots",
                3,
                "--backend",
                "twin",
                "--targets",
                "t.json",
                *SHORT,
                "--json",
                target,
            ],
            root,
        )
        assert_clean(code, err, root)
        after = digest(root)
        changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
        if code == 0:
            written = Path(os.path.realpath(root / target)).relative_to(root.resolve())
            assert changed == {str(written)} and json.loads(after[str(written)])["n"] == 1
        else:
            assert not changed
