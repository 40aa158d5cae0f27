"""The MuJoCo Warp backend (``backend="warp"``) scores like the mujoco backend: the same successes
on test targets at N = 5, costs within what float32 explains, per-row physics, partial resets and
broken cables handled as the other backends do. Runs where the ``warp`` extra is installed (CI
installs it); the missing-extra error is checked everywhere.

The suite compares the first 20 test targets per controller (all 100 take ~25 s of Warp per
controller on this 2-core CPU); ``python tests/test_warp_backend.py`` compares all 100 for the
baseline, gfs and qlearn and prints the gaps. Warp steps in float32 (2.2e-6 m from C MuJoCo over
1 s, tests/test_tools.py). Measured on 20 / 100 targets:

- baseline (a smooth law): same successes (all), per-episode cost within 1.1e-5 / 1.5e-5,
  final distance within 4.3e-6 / 4.6e-6 m, arrival times identical;
- gfs (the shipped fuzzy controller): same successes (all), arrivals and breaks, mean cost
  within 5.1e-4 / 2.0e-4 (relative). Single episodes move more (up to 3.7 % in cost and 0.38 s
  in arrival on the 100): the fuzzy controller amplifies any 1e-7 perturbation into a different,
  equally good path. Rounding only its commands to float32, in float64 MuJoCo, already moves a
  cost by 1.2 % and an arrival by 0.16 s. So it is held to its outcomes and its mean cost.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.target_sets import irregular_layouts, sample_targets, scenario_set
from cable_mj.errors import CableMJError
from cable_mj.methods import load_policy
from cable_mj.physics.backends import Rows
from cable_mj.physics.backends.warp import WarpBackend
from cable_mj.physics.params import CableParams

P5 = CableParams(n_robots=5)
#: Test targets per controller in the suite (see the module docstring).
TARGETS = 20
#: Per-episode cost and final-distance (m) bounds under the baseline (measured 1.1e-5 and 4.3e-6).
BASELINE_COST, BASELINE_SSE = 1e-4, 2e-5
#: Mean-cost bound, relative, under the fuzzy controller (measured 5.1e-4).
GFS_MEAN_COST = 2e-3


def compare(method: str, count: int) -> dict:
    """Both backends on the first ``count`` test targets at N = 5: the episodes and the largest gaps."""
    targets = scenario_set(P5, "test", count)
    mj, wp = (run_episodes(P5, load_policy(method, P5), targets, backend=b) for b in ("mujoco", "warp"))
    return {
        "mujoco": mj,
        "warp": wp,
        "cost": np.max(np.abs(mj.cost - wp.cost)),
        "relative_cost": np.max(np.abs(mj.cost - wp.cost) / mj.cost),
        "mean_cost": abs(mj.cost.mean() - wp.cost.mean()) / mj.cost.mean(),
        "sse": np.max(np.abs(mj.sse - wp.sse)),
        "arrival_s": np.nanmax(np.abs(mj.arrival_time - wp.arrival_time), initial=0.0),
    }


def _same_outcomes(result: dict) -> None:
    mj, wp = result["mujoco"], result["warp"]
    for field in ("success", "arrived", "broken"):
        np.testing.assert_array_equal(getattr(wp, field), getattr(mj, field), err_msg=field)


def test_baseline_scores_as_mujoco_does_to_float32():
    pytest.importorskip("mujoco_warp")
    result = compare("baseline", TARGETS)
    _same_outcomes(result)
    assert result["mujoco"].success.sum() == TARGETS  # and these are successes, not agreeing failures
    assert result["cost"] <= BASELINE_COST and result["sse"] <= BASELINE_SSE
    np.testing.assert_array_equal(result["warp"].arrival_time, result["mujoco"].arrival_time)


def test_shipped_fuzzy_controller_has_the_same_successes_as_on_mujoco():
    pytest.importorskip("mujoco_warp")
    result = compare("gfs", TARGETS)
    _same_outcomes(result)
    assert result["mujoco"].success.sum() == TARGETS
    assert result["mean_cost"] <= GFS_MEAN_COST


def test_per_row_physics_and_partial_resets_step_as_mujoco_does():
    """Irregular layouts and a heavier object in one batch (batched model fields), a partial reset
    midway: every row stays within float32 of MuJoCo. Random voltages shake the stiff cables
    (~35 Hz), so velocities carry the float32 position error times the cable frequency: measured
    2.2e-6 m and 1.7e-4 m/s at most over this second."""
    pytest.importorskip("mujoco_warp")
    params = P5.with_episode(1.0)
    layouts = irregular_layouts(5, 3, seed=4)
    physics = [params.replace(robot_positions=tuple(map(tuple, r))) for r in layouts] + [params.replace(mass=0.03)]
    targets = np.array([sample_targets(p, 1, seed=k)[0] for k, p in enumerate(physics)])
    envs = [BatchEnv(params, 4, backend=b) for b in ("mujoco", "warp")]
    rng = np.random.default_rng(0)
    for env in envs:
        env.reset(targets, physics=physics)
    for k in range(params.n_control_steps):
        volts = rng.uniform(-4, 8, (4, 5))
        (_, reward_mj, done_mj, _), (_, reward_wp, done_wp, _) = (env.step(volts) for env in envs)
        mj, wp = (env.state() for env in envs)
        np.testing.assert_allclose(wp.obj_pos, mj.obj_pos, atol=1e-5)
        np.testing.assert_allclose(wp.reel_pos, mj.reel_pos, atol=1e-5)
        np.testing.assert_allclose(wp.obj_vel, mj.obj_vel, atol=1e-3)
        np.testing.assert_allclose(reward_wp, reward_mj, atol=1e-5)
        np.testing.assert_array_equal(done_wp, done_mj)
        if k == 20:
            for env in envs:
                env.reset(targets[::-1], physics=physics[::-1], mask=np.array([True, False, True, False]))
    assert len({tuple(np.round(p, 3)) for p in wp.obj_pos}) == 4  # the rows did run different systems
    a, b = (env.episodes() for env in envs)
    np.testing.assert_allclose(b.cost, a.cost, rtol=1e-4)
    for env in envs:
        env.close()


class _Constant:
    def act(self, inputs):
        return np.full(len(inputs), 12.0)


def test_a_broken_cable_stops_the_row_at_the_break_step():
    """All motors at +12 V stretch every cable past its break length: the row stops at the same
    step as on MuJoCo and keeps that step's state."""
    pytest.importorskip("mujoco_warp")
    params = CableParams(n_robots=3, episode_s=8.0)  # breaks at 6.594 s on both
    policy = DecentralisedPolicy([_Constant()] * 3)
    mj, wp = (run_episodes(params, policy, [[0.1, 0.0]], backend=b, record=True) for b in ("mujoco", "warp"))
    assert wp.broken[0] and mj.broken[0] and abs(wp.t_end[0] - mj.t_end[0]) <= 2 * params.timestep
    after = wp.trajectories["time"] > wp.t_end[0]
    assert after.any() and np.all(wp.trajectories["qpos"][0, after] == wp.trajectories["qpos"][0, after][0])
    np.testing.assert_allclose(wp.trajectories["qpos"][0, -1], mj.trajectories["qpos"][0, -1], atol=1e-4)


def test_a_difference_warp_cannot_batch_is_a_one_line_error():
    """BatchEnv already keeps the time base shared; the backend itself refuses it too, naming the field."""
    pytest.importorskip("mujoco_warp")
    rows = Rows.empty(P5, 2)
    rows.params[1] = P5.replace(timestep=0.0005)
    backend = WarpBackend(rows, None)
    with pytest.raises(CableMJError, match="cannot give episodes different opt") as err:
        backend.reset_rows(np.arange(2))
    assert "\n" not in str(err.value)


def test_without_the_extra_the_warp_backend_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # import fails as if not installed
    with pytest.raises(CableMJError, match=r"pip install 'cable_mj\[warp\]'") as err:
        BatchEnv(P5, 2, backend="warp")
    assert "\n" not in str(err.value)


def rounded_commands_gap(method: str, count: int) -> dict:
    """float64 MuJoCo twice, the second time with the controller's commands rounded to float32:
    how far a perturbation of that size alone moves the scores."""
    targets = scenario_set(P5, "test", count)
    policy = load_policy(method, P5)

    class Rounded:
        frame = policy.frame

        def __call__(self, inputs):
            return policy(inputs).astype(np.float32).astype(np.float64)

    exact, rounded = (run_episodes(P5, pol, targets, backend="mujoco") for pol in (policy, Rounded()))
    return {
        "relative_cost": np.max(np.abs(exact.cost - rounded.cost) / exact.cost),
        "arrival_s": np.nanmax(np.abs(exact.arrival_time - rounded.arrival_time), initial=0.0),
    }


if __name__ == "__main__":
    for name in ("baseline", "gfs", "qlearn"):
        r = compare(name, 100)
        same = all(
            np.array_equal(getattr(r["mujoco"], f), getattr(r["warp"], f)) for f in ("success", "arrived", "broken")
        )
        print(
            f"{name}: successes mujoco {r['mujoco'].success.sum()} warp {r['warp'].success.sum()}, same "
            f"successes/arrivals/breaks: {same}; max |d cost| {r['cost']:.2e} ({100 * r['relative_cost']:.2f} %), "
            f"mean cost {r['mean_cost']:.1e} (relative), max |d sse| {r['sse']:.2e} m, "
            f"max |d arrival| {r['arrival_s']:.3f} s"
        )
    r = rounded_commands_gap("gfs", 100)
    print(
        f"gfs on mujoco, commands rounded to float32: max |d cost| {100 * r['relative_cost']:.2f} %, "
        f"max |d arrival| {r['arrival_s']:.3f} s"
    )
