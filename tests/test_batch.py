"""BatchEnv: rows are independent episodes (partial resets, per-row physics, delays, dead motors),
both backends agree, inputs are exactly observations.scaled_inputs, effort is measured."""

from __future__ import annotations

import numpy as np
import pytest

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.observations import scaled_inputs
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import sample_targets
from cable_mj.envs.tasks import MAX_DELAY
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams

P3 = CableParams(n_robots=3, episode_s=1.0)


def _run(env: BatchEnv, volts, periods: int):
    out = []
    for _ in range(periods):
        out.append(env.step(volts))
    return out


@pytest.mark.parametrize("frame", ["world", "robot"])
def test_inputs_are_scaled_inputs_of_the_state(frame):
    env = BatchEnv(P3, 64, frame=frame)
    env.reset(sample_targets(P3, 64, seed=0))
    obs, *_ = _run(env, np.random.default_rng(0).uniform(-12, 12, (64, 3)), 10)[-1]
    s = env.state()
    np.testing.assert_array_equal(
        obs,
        scaled_inputs(P3, env.rows.robots, s.obj_pos, s.obj_vel, env.targets, frame=frame, center=env.rows.home_obj),
    )


def test_a_partial_reset_leaves_the_other_rows_running_unchanged():
    targets = sample_targets(P3, 6, seed=1)
    a, b = BatchEnv(P3, 6), BatchEnv(P3, 6)
    a.reset(targets)
    b.reset(targets)
    volts = np.full((6, 3), 4.0)
    _run(a, volts, 5)
    _run(b, volts, 5)
    mask = np.array([True, False, True, False, False, False])
    b.reset(targets[::-1], mask=mask)
    assert np.all(b.steps[mask] == 0) and np.all(b.steps[~mask] == 5)
    obs_a, *_ = _run(a, volts, 3)[-1]
    obs_b, *_ = _run(b, volts, 3)[-1]
    np.testing.assert_array_equal(obs_a[~mask], obs_b[~mask])
    np.testing.assert_array_equal(b.targets[mask], targets[::-1][mask])


def test_rows_run_their_own_physics_as_separate_envs_do():
    heavy = P3.replace(mass=0.05, stiffness=60.0)
    targets = np.array([[0.05, 0.02], [0.05, 0.02]])
    mixed = BatchEnv(P3, 2)
    mixed.reset(targets, physics=[P3, heavy])
    alone = BatchEnv(heavy, 1)
    alone.reset(targets[1:])
    volts = np.array([[3.0, 1.0, 0.5]])
    for _ in range(20):
        obs_m, *_ = mixed.step(np.repeat(volts, 2, axis=0))
        obs_a, *_ = alone.step(volts)
    np.testing.assert_array_equal(obs_m[1], obs_a[0])
    assert not np.array_equal(obs_m[0], obs_m[1])
    with pytest.raises(CableMJError, match="may not change n_robots"):
        mixed.reset(targets, physics=[P3, CableParams(n_robots=4)])


def test_a_delay_holds_the_home_voltage_then_applies_old_commands():
    env = BatchEnv(P3, 2, record=True)
    env.reset(np.array([[0.05, 0.0]] * 2), delay=np.array([0, 2]))
    commands = [np.full((2, 3), v) for v in (5.0, 6.0, 7.0, 8.0)]
    for c in commands:
        env.step(c)
    volts = env.episodes().trajectories["volts"]
    np.testing.assert_array_equal(volts[0, :4, 0], [5.0, 6.0, 7.0, 8.0])
    np.testing.assert_allclose(volts[1, :4, 0], [P3.hold_voltage, P3.hold_voltage, 5.0, 6.0])
    with pytest.raises(CableMJError, match="delay must be whole control periods"):
        env.reset(np.zeros((2, 2)), delay=np.array([0, MAX_DELAY + 1]))


def test_committed_volts_are_what_the_motors_get_next():
    env = BatchEnv(P3, 3, record=True)
    env.reset(
        np.array([[0.05, 0.0]] * 3), delay=np.array([0, 1, 3]), dead=np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0]], bool)
    )
    rng = np.random.default_rng(0)
    for _ in range(2):
        env.step(rng.uniform(-12, 12, (3, 3)))
    committed, k = env.committed(), int(env.steps[0])
    assert committed.shape == (3, 3, 3)
    for _ in range(3):
        env.step(rng.uniform(-12, 12, (3, 3)))
    volts = env.episodes().trajectories["volts"]
    for b, d in enumerate(env.delay):
        np.testing.assert_array_equal(committed[:d, b], volts[b, k : k + d])
    assert np.all(committed[:, 2, 1] == 0.0)


def test_dead_motors_get_zero_volts_and_the_object_drifts_away_from_them():
    dead = np.array([[True, False, False], [False, False, False]])
    ep = run_episodes(P3, baseline_policy(P3), np.zeros((2, 2)), dead=dead, record=True)
    volts = ep.trajectories["volts"]
    assert np.all(volts[0, :, 0] == 0.0) and np.all(volts[1, :, 0] != 0.0)
    pos = ep.trajectories["obj_pos"][0, -1]
    assert np.linalg.norm(pos - P3.robots[0]) > np.linalg.norm(P3.robots[0]) + 0.002  # robot 0 lets go


def test_backends_agree_row_by_row_with_partial_resets():
    targets = sample_targets(P3, 8, seed=3)
    envs = [BatchEnv(P3, 8, backend=b) for b in ("twin", "mujoco")]
    rng = np.random.default_rng(1)
    for env in envs:
        env.reset(targets)
    for k in range(30):
        volts = rng.uniform(-12, 12, (8, 3))
        results = [env.step(volts) for env in envs]
        if k == 10:
            for env in envs:
                env.reset(targets[::-1], mask=np.arange(8) < 3)
        np.testing.assert_allclose(results[0][0], results[1][0], atol=1e-9)
        np.testing.assert_array_equal(results[0][2], results[1][2])
    a, b = (env.episodes() for env in envs)
    np.testing.assert_allclose(a.cost, b.cost, rtol=1e-9)
    np.testing.assert_allclose(a.energy_j, b.energy_j, rtol=1e-9)


def test_effort_metrics_on_constant_commands():
    params = CableParams(n_robots=3, episode_s=2.0)
    volts = params.hold_voltage
    ep = run_episodes(params, _Constant(3, volts), np.zeros((1, 2)))
    assert ep.mean_abs_dv[0] == 0.0 and ep.ripple_v[0] == pytest.approx(0.0, abs=1e-12)
    # at rest, the electrical power is V^2 / R per motor
    resistance = params.motor_damping / params.motor_gain**2
    np.testing.assert_allclose(ep.energy_j[0], 3 * volts**2 / resistance * params.episode_s, rtol=1e-6)
    alternating = run_episodes(params, _Alternating(3, 0.0, 4.0), np.zeros((1, 2)))
    assert alternating.mean_abs_dv[0] == pytest.approx(
        4.0 * (params.n_control_steps - 1 + 0.5) / params.n_control_steps, rel=0.05
    )
    assert alternating.ripple_v[0] == pytest.approx(2.0, rel=1e-6)


class _Constant:
    frame, name = "world", "constant"

    def __init__(self, n, volts):
        self.n_robots, self.volts = n, volts

    def __call__(self, inputs):
        return np.full(inputs.shape[:2], self.volts)


class _Alternating(_Constant):
    def __init__(self, n, low, high):
        super().__init__(n, low)
        self.levels, self.k = (low, high), 0

    def __call__(self, inputs):
        self.k += 1
        return np.full(inputs.shape[:2], self.levels[self.k % 2])


def test_bad_arguments_are_one_line_errors():
    env = BatchEnv(P3, 2)
    for kwargs, message in (
        ({"layouts": np.zeros((2, 4, 2))}, "layouts must have shape"),
        ({"dead": np.zeros((2, 3))}, "dead must be a boolean"),
        ({"mask": np.array([1, 0])}, "mask must be a boolean"),
        ({"physics": [P3]}, "physics must list one CableParams per episode"),
    ):
        with pytest.raises(CableMJError, match=message):
            env.reset(np.zeros((2, 2)), **kwargs)
    with pytest.raises(CableMJError, match="unknown backend"):
        BatchEnv(P3, 2, backend="bullet")
    with pytest.raises(CableMJError, match="batch must be a positive integer"):
        BatchEnv(P3, 0)


def test_a_moving_target_holds_over_each_period_and_is_scored_against():
    params = CableParams(n_robots=3, episode_s=0.4, hold_s=0.2)
    k = params.n_control_steps
    t = np.arange(k + 1) * params.control_period
    path = np.stack([0.05 * np.cos(2 * t), 0.05 * np.sin(2 * t)], axis=1)
    moving, fixed = BatchEnv(params, 2, record=True), BatchEnv(params, 1)
    moving.reset(paths=np.stack([path, np.repeat(path[:1], k + 1, axis=0)]))
    fixed.reset(path[:1])
    volts = np.full((2, 3), 2.5)
    for step in range(k):
        _, reward, _, _ = moving.step(volts)
        _, still_reward, _, _ = fixed.step(volts[:1])
        if step < k - 1:
            np.testing.assert_array_equal(moving.targets[0], path[step + 1])
    np.testing.assert_array_equal(reward[1], still_reward[0])  # a path that stands still is a fixed target
    traj = moving.episodes().trajectories
    np.testing.assert_array_equal(traj["target_path"][0, :k], path[:k])
    np.testing.assert_allclose(traj["dist"][0], np.linalg.norm(traj["obj_pos"][0] - traj["target_path"][0], axis=1))
    with pytest.raises(CableMJError, match="a target or a target path"):
        moving.reset(targets=np.zeros((2, 2)), paths=np.zeros((2, k + 1, 2)))
    with pytest.raises(CableMJError, match="outside"):
        moving.reset(paths=np.full((2, k + 1, 2), 0.4))


def test_proprio_inputs_are_each_robots_own_reel_and_current_seeded():
    """The ``proprio`` set: the four inputs, then each robot's reel length from home, reel speed
    and motor current (V - K v) / V_max, through noise of PROPRIO_NOISE, the same for the same seed."""
    from cable_mj.envs.observations import PROPRIO_NOISE, REEL_SPEED_SCALE
    from cable_mj.physics import kernels

    params = CableParams(n_robots=3)
    targets = sample_targets(params, 4, seed=2)
    envs = [BatchEnv(params, 4, observations=o) for o in ("paper", "proprio", "proprio")]
    for env in envs:
        env.reset(targets, seed=3)
    volts = np.tile([6.0, -3.0, 2.0], (4, 1))
    paper, a, b = (env.step(volts)[0] for env in envs)
    assert paper.shape == (4, 3, 4) and a.shape == (4, 3, 7) and np.array_equal(a, b)
    assert np.array_equal(a[..., :4], paper)
    state, c = envs[1].state(), envs[1].rows.constants
    exact = np.stack(
        [
            (state.reel_pos - envs[1].rows.home_reel) / params.rho_scale,
            state.reel_vel / REEL_SPEED_SCALE,
            (volts - c[kernels.EMF_K][:, None] * state.reel_vel) / params.max_voltage,
        ],
        axis=2,
    )
    assert np.all(np.abs(a[..., 4:] - exact) < 5 * np.asarray(PROPRIO_NOISE))
    assert not np.array_equal(a[..., 4:], exact)  # there is noise


def test_a_compiled_period_is_a_step():
    """kernels.period on BatchEnv.kernel_view's arrays: the inputs, reward, breaks and inside
    share step returns, and the same state after, over periods of random commands on rows with
    their own physics, delays, dead motors, sensor noise and one cable that breaks (reeling in
    at full voltage). All exactly: both take the angle from libm's atan2."""
    from cable_mj.physics import kernels

    rows = 6
    physics = [P3, P3.replace(mass=0.05), P3, P3.replace(noload_speed=2.0), P3, P3.replace(break_length=1.52)]
    reset = dict(
        physics=physics,
        delay=np.array([0, 1, 3, 0, 2, 0]),
        dead=np.zeros((rows, 3), bool) | (np.arange(3) == 1) * (np.arange(rows) == 2)[:, None],
        noise=np.array([0.0, 0.01, 0.0, 0.02, 0.0, 0.0]),
        seed=4,
    )
    targets = sample_targets(P3, rows, seed=2)
    stepped, compiled = BatchEnv(P3, rows, frame="robot"), BatchEnv(P3, rows, frame="robot")
    stepped.reset(targets, **reset)
    compiled.reset(targets, **reset)
    view = compiled.kernel_view()
    rng = np.random.default_rng(1)
    inputs, progress, broken, inside = np.empty((rows, 3, 4)), np.empty(rows), np.empty(rows, bool), np.empty(rows)
    breaks = 0
    for _ in range(P3.n_control_steps):
        volts = rng.uniform(-12, 12, (rows, 3))
        volts[5] = 12.0
        noise = compiled.rng.normal(size=(rows, 3, 4))
        obs, reward, _, info = stepped.step(volts)
        kernels.period(*view, volts, compiled.noise, noise, inputs, progress, broken, inside)
        np.testing.assert_array_equal(inputs, obs)
        np.testing.assert_array_equal(progress, reward)
        np.testing.assert_array_equal(broken, info["broken"])
        np.testing.assert_array_equal(inside, info["inside"])
        breaks += int(broken.sum())
    assert breaks == 1 and compiled.steps[5] < P3.n_control_steps
    for name in ("steps", "live", "applied", "abs_dv", "ripple_sum", "ripple_sq", "acc"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(stepped, name), err_msg=name)
    np.testing.assert_array_equal(compiled.state().obj_pos, stepped.state().obj_pos)
    with pytest.raises(CableMJError, match="compiled loop"):
        BatchEnv(P3, 2, record=True).kernel_view()
