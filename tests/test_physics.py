"""Cross-checks: MuJoCo, the numba twin and the paper's Eqn 1 are one physics (issue 2 §5)."""

import mujoco
import numpy as np
import pytest

from cable_mj.physics.model import build_model
from cable_mj.physics.twin import Twin
from cable_mj.reports.crosscheck import LAYOUTS, acceleration_errors, run_both, trajectory_error


@pytest.mark.parametrize("name", LAYOUTS)
def test_accelerations_match_mujoco_and_eqn1(name):
    params = LAYOUTS[name]
    errors = acceleration_errors(params, count=1000)
    assert errors["slack"] > 50, "the sample must include slack cables"
    assert errors["twin_vs_mujoco"] <= 1e-9
    if params.is_regular:
        assert errors["taut"] > 100
        assert errors["eqn1_vs_mujoco"] <= 1e-9


@pytest.mark.parametrize("name", ["n3", "n5"])
def test_trajectories_match_under_random_voltages(name):
    assert trajectory_error(LAYOUTS[name], sequences=20) <= 1e-9


def test_reel_stop_matches_mujoco():
    """Releasing a slack cable drives the reel into its travel stop; both models stop it alike."""
    params = LAYOUTS["n3"]
    state = Twin(params).home(1)
    state.reel_pos[0, 0] = params.reel_min + 0.02
    schedule = np.tile([-12.0, params.hold_voltage, params.hold_voltage], (1500, 1))
    err, _, _ = run_both(params, schedule, state0=state)
    assert err <= 1e-9


@pytest.mark.parametrize("name", ["n3", "n5", "irregular4"])
def test_break_at_same_step(name):
    params = LAYOUTS[name]
    twin = Twin(params)
    state = twin.home(1)
    state.reel_pos[0] += 0.4  # every cable near 1.9 m on robot 0
    schedule = np.full((3000, params.n_robots), 12.0)
    _, break_mj, break_twin = run_both(params, schedule, state0=state)
    assert break_mj is not None and break_mj == break_twin


@pytest.mark.parametrize("name", LAYOUTS)
def test_home_is_at_rest(name):
    params = LAYOUTS[name]
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    assert np.max(np.abs(data.qacc)) < 1e-9
    np.testing.assert_allclose(data.ten_length, params.initial_cable_length, atol=1e-12)
    obj_acc, reel_acc = Twin(params).accelerations(
        Twin(params).home(1), np.full((1, params.n_robots), params.hold_voltage)
    )
    assert np.max(np.abs(obj_acc)) < 1e-9 and np.max(np.abs(reel_acc)) < 1e-9


def test_reeling_in_moves_object_toward_that_robot():
    params = LAYOUTS["n5"]
    twin = Twin(params)
    state = twin.home(1)
    volts = np.full((1, 5), params.hold_voltage)
    volts[0, 2] = 12.0
    twin.step(state, volts, nsteps=500)
    toward = params.robots[2] / np.linalg.norm(params.robots[2])
    moved = state.obj_pos[0] - params.home_object_position
    assert moved @ toward > 0.005  # the other, held cables stretch, so less than the 4 cm reeled
    assert abs(moved @ np.array([-toward[1], toward[0]])) < 1e-3 * np.linalg.norm(moved) + 1e-9


def test_slack_cable_exerts_nothing():
    params = LAYOUTS["n3"]
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[2] = 0.3  # cable 0 at 0.8 m: slack
    mujoco.mj_forward(model, data)
    assert data.ten_length[0] < params.rest_length
    assert data.qfrc_passive[2] == 0.0  # no spring force on reel 0
    twin = Twin(params)
    state = twin.home(1)
    state.reel_pos[0, 0] = 0.3
    assert twin.tensions(state)[0, 0] == 0.0
    # object feels only cables 1 and 2, which pull it away from robot 0
    obj_acc, _ = twin.accelerations(state, np.zeros((1, 3)))
    assert obj_acc[0] @ params.robots[0] < 0
