"""Cross-checks: MuJoCo, the numba twin and the paper's Eqn 1 are one physics (issue 2 §5)."""

import mujoco
import numpy as np
import pytest

from cable_mj.model import build_model
from cable_mj.params import CableParams
from cable_mj.twin import Twin, TwinState

LAYOUTS = {
    "n3": CableParams(n_robots=3),
    "n5": CableParams(n_robots=5),
    "irregular4": CableParams(robot_positions=((0.05, 0.55), (-0.5, 0.1), (-0.2, -0.45), (0.45, -0.3))),
}


def _mj_state(data, obj_pos, obj_vel, reel_pos, reel_vel, volts):
    data.qpos[:2], data.qpos[2:] = obj_pos, reel_pos
    data.qvel[:2], data.qvel[2:] = obj_vel, reel_vel
    data.ctrl[:] = volts


def _random_states(params, count, rng):
    """Object anywhere in the workspace, spools anywhere in their travel (a few past the stops),
    so that some cables are slack and some reels sit on a stop."""
    from cable_mj.scenarios import sample_targets
    n = params.n_robots
    obj = sample_targets(params, count, seed=int(rng.integers(1 << 30)))
    reel = rng.uniform(params.reel_min - 0.01, 1.6, size=(count, n))
    return TwinState(obj_pos=obj, obj_vel=rng.normal(scale=0.3, size=(count, 2)), reel_pos=reel,
                     reel_vel=rng.normal(scale=0.1, size=(count, n)), broken=np.zeros(count, bool))


@pytest.mark.parametrize("name", LAYOUTS)
def test_accelerations_match_mujoco_and_eqn1(name):
    params = LAYOUTS[name]
    model, twin = build_model(params), Twin(params)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    state = _random_states(params, 1000, rng)
    volts = rng.uniform(-12, 12, size=(1000, params.n_robots))
    obj_acc, reel_acc = twin.accelerations(state, volts)
    lengths = twin.cable_lengths(state)
    worst, worst_eqn1, n_taut, n_slack = 0.0, 0.0, 0, 0
    for b in range(1000):
        _mj_state(data, state.obj_pos[b], state.obj_vel[b], state.reel_pos[b], state.reel_vel[b], volts[b])
        mujoco.mj_forward(model, data)
        ours = np.concatenate([obj_acc[b], reel_acc[b]])
        worst = max(worst, np.max(np.abs(ours - data.qacc) / np.maximum(np.abs(data.qacc), 1.0)))
        n_slack += int(np.any(lengths[b] < params.rest_length))
        if params.is_regular and np.all(lengths[b] > params.rest_length):
            n_taut += 1
            u = params.robots - state.obj_pos[b]
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            k, n = params.stiffness, params.n_robots
            literal = (k * ((state.reel_pos[b] - params.rest_length)[:, None] * u).sum(0) - k * n * state.obj_pos[b])
            worst_eqn1 = max(worst_eqn1, np.max(np.abs(literal / params.mass - data.qacc[:2])
                                                / np.maximum(np.abs(data.qacc[:2]), 1.0)))
    assert n_slack > 50, "the sample must include slack cables"
    assert worst <= 1e-6
    if params.is_regular:
        assert n_taut > 100
        assert worst_eqn1 <= 1e-6


def _run_both(params, volt_schedule, state0=None):
    """Step MuJoCo and the twin side by side; returns per-step object/reel errors and break steps."""
    model, twin = build_model(params), Twin(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    state = twin.home(1) if state0 is None else state0
    _mj_state(data, state.obj_pos[0], state.obj_vel[0], state.reel_pos[0], state.reel_vel[0], volt_schedule[0])
    err, break_mj, break_twin = 0.0, None, None
    for step, volts in enumerate(volt_schedule):
        data.ctrl[:] = volts
        mujoco.mj_step(model, data)
        twin.step(state, volts[None])
        err = max(err, np.max(np.abs(data.qpos[:2] - state.obj_pos[0])), np.max(np.abs(data.qpos[2:] - state.reel_pos[0])))
        mujoco.mj_fwdPosition(model, data)  # mj_step leaves ten_length at the pre-step state
        if break_mj is None and np.any(data.ten_length > params.break_length):
            break_mj = step
        if break_twin is None and state.broken[0]:
            break_twin = step
        if break_mj is not None and break_twin is not None:
            break
    return err, break_mj, break_twin


@pytest.mark.parametrize("name", ["n3", "n5"])
def test_trajectories_match_under_random_voltages(name):
    params = LAYOUTS[name]
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        holds = rng.uniform(-12, 12, size=(10, params.n_robots))  # ten 200 ms holds = 2 s
        schedule = np.repeat(holds, 200, axis=0)
        err, _, _ = _run_both(params, schedule)
        worst = max(worst, err)
    assert worst <= 1e-6


def test_reel_stop_matches_mujoco():
    """Releasing a slack cable drives the reel into its travel stop; both models stop it alike."""
    params = LAYOUTS["n3"]
    state = Twin(params).home(1)
    state.reel_pos[0, 0] = params.reel_min + 0.02
    schedule = np.tile([-12.0, params.hold_voltage, params.hold_voltage], (1500, 1))
    err, _, _ = _run_both(params, schedule, state0=state)
    assert err <= 1e-6


@pytest.mark.parametrize("name", ["n3", "n5", "irregular4"])
def test_break_at_same_step(name):
    params = LAYOUTS[name]
    twin = Twin(params)
    state = twin.home(1)
    state.reel_pos[0] += 0.4  # every cable near 1.9 m on robot 0
    schedule = np.full((3000, params.n_robots), 12.0)
    _, break_mj, break_twin = _run_both(params, schedule, state0=state)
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
    obj_acc, reel_acc = Twin(params).accelerations(Twin(params).home(1), np.full((1, params.n_robots), params.hold_voltage))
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
