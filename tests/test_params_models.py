"""Parameters validate their input; committed models match the generator and load as they are."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cable_mj.commands.models import SHIPPED_MODELS
from cable_mj.envs.target_sets import check_targets, scenario_set
from cable_mj.errors import CableMJError
from cable_mj.physics.model import build_model, dcmotor_supported, to_xml
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import Twin
from cable_mj.reports.crosscheck import actuator_forms_difference

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"n_robots": 2}, "n_robots must be an integer >= 3"),
        ({"n_robots": 3.5}, "n_robots"),
        ({"stiffness": 0.0}, "stiffness must be a positive"),
        ({"mass": -1.0}, "mass must be a positive"),
        ({"mass": float("nan")}, "mass"),
        ({"timestep": 0.002}, "at most 1 ms"),
        ({"control_period": 0.0215}, "whole number"),
        ({"robot_positions": ((1, 0), (2, 0), (3, 0))}, "surround"),
    ],
)
def test_bad_parameters_are_one_line_errors(kwargs, words):
    with pytest.raises(CableMJError, match=words) as err:
        CableParams(**kwargs)
    assert "\n" not in str(err.value)


def test_regular_layout():
    p = CableParams(n_robots=5)
    np.testing.assert_allclose(np.linalg.norm(p.robots, axis=1), 0.5)
    np.testing.assert_allclose(p.robots[0], [0, 0.5], atol=1e-15)
    r0, r1 = p.robots[0], p.robots[1]
    assert r0[0] * r1[1] - r0[1] * r1[0] > 0  # counter-clockwise
    np.testing.assert_allclose(p.home_reel_lengths, 1.0)


def test_irregular_layout_starts_in_equilibrium():
    p = CableParams(robot_positions=((0.1, 0.6), (-0.5, 0.0), (0.2, -0.5)))
    u = p.robots - p.home_object_position
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(u.sum(0), 0.0, atol=1e-9)


def _arrays(model: mujoco.MjModel) -> dict:
    return {k: getattr(model, k) for k in dir(model) if isinstance(getattr(model, k, None), np.ndarray)}


@pytest.mark.parametrize("name", sorted(SHIPPED_MODELS))
def test_committed_model_matches_generator(name):
    """Text-identical under the MuJoCo that wrote the file; under any other (whose XML writer may
    lay it out differently) the compiled models are equal, array by array."""
    committed, generated = (MODELS / name).read_text(), to_xml(SHIPPED_MODELS[name])
    hint = f"models/{name} drifted from the generator: run `cable-mj build-models`"
    if f"(MuJoCo {mujoco.__version__})" in committed:
        assert committed == generated, hint
    a = _arrays(mujoco.MjModel.from_xml_string(committed))
    b = _arrays(mujoco.MjModel.from_xml_string(generated))
    assert a.keys() == b.keys() and len(a) > 100
    differ = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert not differ, f"{hint} (differs in {differ})"


def test_affine_and_dcmotor_forms_step_identically():
    if not dcmotor_supported():
        pytest.skip(f"MuJoCo {mujoco.__version__} has no dcmotor")
    assert actuator_forms_difference(CableParams(n_robots=3), sequences=2) == 0.0


def test_unknown_actuator_form_is_a_one_line_error():
    with pytest.raises(CableMJError, match="unknown actuator form 'servo'"):
        build_model(CableParams(), actuator="servo")


def test_xml_says_why_the_integrator_must_stay_implicit():
    xml = (MODELS / "cable3.xml").read_text()
    note = xml[: xml.index("<option ")]
    assert 'Keep integrator="implicitfast"' in note[note.rindex("<!--") :] and "17 us" in note


@pytest.mark.parametrize("name", sorted(SHIPPED_MODELS))
def test_committed_model_loads_in_plain_mujoco(name):
    params = SHIPPED_MODELS[name]
    model = mujoco.MjModel.from_xml_path(str(MODELS / name))
    n = params.n_robots
    assert (model.nu, model.ntendon, model.nq) == (n, n, n + 2)
    assert [model.actuator(i).name for i in range(n)] == [f"motor{i}" for i in range(n)]
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-12, 12]] * n)
    assert model.camera("top") and model.camera("perspective") and model.key("home")
    # The XML stores 6 significant digits: the file's physics equals the generator's to ~1e-6.
    data, exact = mujoco.MjData(model), build_model(params)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.ten_length, params.initial_cable_length, atol=2e-6)
    assert np.max(np.abs(data.qacc)) < 0.05  # vs ~5e3 m/s^2 for a 1 cm displacement
    assert exact.opt.integrator == model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_targets_outside_workspace_are_refused():
    p = CableParams(n_robots=3)
    with pytest.raises(CableMJError, match="outside the 3-robot workspace"):
        check_targets(p, [[0.0, 0.0], [0.0, 0.45]])
    with pytest.raises(CableMJError, match="not a finite point"):
        check_targets(p, [[np.nan, 0.0]])


def test_scenario_sets_are_seeded_and_inside():
    p = CableParams(n_robots=5)
    a, b = scenario_set(p, "test"), scenario_set(p, "test")
    np.testing.assert_array_equal(a, b)
    assert a.shape == (100, 2)
    check_targets(p, a)
    assert not np.allclose(scenario_set(p, "train", 12), a[:12])
    np.testing.assert_array_equal(scenario_set(p, "train", 12), scenario_set(p, "train", 50)[:12])


def test_nan_voltage_is_refused():
    p = CableParams(n_robots=3)
    twin = Twin(p)
    with pytest.raises(CableMJError, match="NaN or infinity"):
        twin.step(twin.home(1), np.array([[1.0, np.nan, 0.0]]))
