"""Tests that catch wrong science: each rule the study's numbers rest on, pinned on hand-made
cases, so a one-line bug in it (a success window off by one step, no hold window, a flipped
sign, a dead motor that still pulls, a GA that breeds its worst) fails here.

Two helpers reach into the evaluator: ``score_distances`` (its per-step metric) and ``episodes``
(``run_episodes`` keywords). They are the only lines to change when the batched environment
renames them (layouts=, dead=).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cable_mj import cli
from cable_mj.envs import rollout
from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.observations import raw_inputs, scaled_inputs
from cable_mj.envs.policy import DecentralisedPolicy
from cable_mj.envs.target_sets import save_targets, scenario_set
from cable_mj.methods import load_policy
from cable_mj.methods.gfs import ga as gfs
from cable_mj.methods.qlearn import learner as ql
from cable_mj.physics import kernels
from cable_mj.physics.params import CableParams

ROOT = Path(__file__).resolve().parents[1]


def episodes(params, policy, targets, dead=None, **kwargs):
    """``run_episodes`` with dead motors (B, N) bool."""
    return rollout.run_episodes(params, policy, targets, dead=dead, **kwargs)


def score_distances(
    params: CableParams, dist: np.ndarray, longest: np.ndarray | None = None, start: float = 0.1
) -> rollout.Episodes:
    """The evaluator's metrics for one crafted episode: ``dist[j - 1]`` is the object-target
    distance after physics step j (j = 1..n), ``longest`` the longest cable then, ``start`` the
    distance at step 0 (the episode's target lies ``start`` from home)."""
    dist = np.asarray(dist, dtype=float)[None]
    longest = np.full_like(dist, params.initial_cable_length) if longest is None else np.asarray(longest)[None]
    env = BatchEnv(params, 1)
    env.reset([[start, 0.0]])
    kernels.score_steps(
        env.rows.constants,
        dist,
        longest,
        np.zeros_like(dist),
        env.live,
        np.array([1]),
        env.rows.track_from,
        params.arrival_radius,
        env.acc,
    )
    return env.episodes()


# -- strict success (docs/protocol.md): within 2 cm for every step of the last 1 s, no break -----------------

P = CableParams()
N_STEPS = P.n_physics_steps  # 20000: t_j = j ms
FAR, NEAR = 0.1, 0.01


def entering_at(step: int, leaving: int | None = None) -> np.ndarray:
    """Distances: far before ``step``, within the radius from it (until ``leaving``)."""
    dist = np.full(N_STEPS, FAR)
    dist[step - 1 :] = NEAR
    if leaving is not None:
        dist[leaving - 1 :] = FAR
    return dist


def test_entering_exactly_at_19_s_succeeds():
    ep = score_distances(P, entering_at(19000))
    assert ep.success[0] and ep.arrived[0]
    assert ep.arrival_time[0] == ep.settling_time[0] == 19.0


def test_entering_one_step_after_19_s_fails():
    ep = score_distances(P, entering_at(19001))
    assert ep.arrived[0] and not ep.success[0] and np.isnan(ep.settling_time[0])
    assert ep.arrival_time[0] == 19.001


def test_leaving_the_radius_at_19_5_s_fails_although_it_arrived():
    ep = score_distances(P, entering_at(5000, leaving=19500))
    assert ep.arrived[0] and ep.arrival_time[0] == 5.0 and not ep.success[0]


def test_a_dip_out_before_the_window_does_not_count():
    dist = entering_at(5000)
    dist[18998] = FAR  # step 18999 only: t = 18.999 s, before the last second
    ep = score_distances(P, dist)
    assert ep.success[0] and ep.settling_time[0] == 19.0 and ep.arrival_time[0] == 5.0


def test_a_break_in_the_last_step_is_no_success_and_pays_the_penalty():
    longest = np.full(N_STEPS, 1.5)
    longest[-1] = P.break_length + 0.01
    ep = score_distances(P, entering_at(1000), longest)
    assert ep.broken[0] and not ep.success[0] and ep.t_end[0] == 20.0
    np.testing.assert_allclose(ep.cost[0], FAR * 0.999 + NEAR * (20.0 - 0.999), rtol=1e-9)


def test_a_start_within_the_radius_is_an_arrival_at_t_0():
    for start in (0.0, P.arrival_radius):  # on the radius counts as within it
        ep = score_distances(P, np.full(N_STEPS, NEAR), start=start)
        assert ep.arrival_time[0] == ep.settling_time[0] == 0.0 and ep.success[0]
    ep = score_distances(P, np.full(N_STEPS, NEAR), start=P.arrival_radius * (1 + 1e-12))
    assert ep.arrival_time[0] == ep.settling_time[0] == 0.001


def test_the_radius_and_the_break_length_are_inclusive_and_exclusive():
    """Exactly on the arrival radius is within it; exactly at the break length is not broken."""
    ep = score_distances(P, np.full(N_STEPS, P.arrival_radius), np.full(N_STEPS, P.break_length))
    assert ep.success[0] and not ep.broken[0] and ep.t_end[0] == 20.0


def test_cost_is_eqn2_integral_of_distance():
    ep = score_distances(P, entering_at(10000))
    np.testing.assert_allclose(ep.cost[0], FAR * 9.999 + NEAR * 10.001, rtol=1e-9)
    assert ep.sse[0] == NEAR


# -- observation geometry against hand-computed values -----------------------------------------------


def test_inputs_of_robot_0_by_hand():
    """Robot 0 at (0, 0.5), target at the origin, object at (0.1, 0) moving at (0.02, 0.03) m/s.
    robot->target = (0, -0.5), robot->object = (0.1, -0.5): the object is sqrt(0.26) - 0.5 m
    farther than the target, and counter-clockwise of it seen from the robot (phi > 0)."""
    robots = CableParams(n_robots=3).robots
    obj, vel, target = np.array([[0.1, 0.0]]), np.array([[0.02, 0.03]]), np.array([[0.0, 0.0]])
    world = raw_inputs(robots, obj, vel, target, frame="world")[0, 0]
    np.testing.assert_allclose(world, [math.sqrt(0.26) - 0.5, math.atan2(0.05, 0.25), 0.02, 0.03], atol=1e-12)
    # robot frame: radial = toward the start point (0, -1 from robot 0), tangential = that turned +90 deg (1, 0)
    local = raw_inputs(robots, obj, vel, target, frame="robot")[0, 0]
    np.testing.assert_allclose(local, [math.sqrt(0.26) - 0.5, math.atan2(0.05, 0.25), -0.03, 0.02], atol=1e-12)


def test_phi_is_negative_when_the_object_is_clockwise_of_the_target():
    """Robot 1 at 210 deg, (-sqrt(3)/4, -1/4); object at the origin, target at (-0.1, 0): seen
    from robot 1 the object is clockwise of the target, and farther away."""
    robots = CableParams(n_robots=3).robots
    x = raw_inputs(robots, np.zeros((1, 2)), np.zeros((1, 2)), np.array([[-0.1, 0.0]]))[0, 1]
    to_target, to_object = np.array([math.sqrt(3) / 4 - 0.1, 0.25]), np.array([math.sqrt(3) / 4, 0.25])
    cross = to_target[0] * to_object[1] - to_target[1] * to_object[0]  # = -0.025
    np.testing.assert_allclose(cross, -0.025, atol=1e-15)
    np.testing.assert_allclose(
        x[:2], [0.5 - np.linalg.norm(to_target), math.atan2(cross, to_target @ to_object)], atol=1e-12
    )
    assert x[0] > 0 and x[1] < 0


def test_robot_frame_faces_the_origin_by_default_and_the_start_point_when_scaled():
    """Raw inputs face the origin unless told otherwise; scaled inputs face the layout's start
    point (its geometric median, not the origin, for an irregular layout) unless told otherwise."""
    params = CableParams(robot_positions=((0.1, 0.6), (-0.5, 0.0), (0.2, -0.5)))
    args = (params.robots, np.zeros((1, 2)) + 0.02, np.array([[0.1, 0.2]]), np.array([[0.0, 0.05]]))
    np.testing.assert_array_equal(raw_inputs(*args, frame="robot"), raw_inputs(*args, frame="robot", center=[0, 0]))
    home = params.home_object_position
    assert np.linalg.norm(home) > 0.01
    scales = np.array([0.5, math.pi / 2, 0.2, 0.2])
    expected = np.clip(raw_inputs(*args, frame="robot", center=home) / scales, -1, 1)
    np.testing.assert_allclose(scaled_inputs(params, *args, frame="robot"), expected, atol=1e-12)
    elsewhere = np.clip(raw_inputs(*args, frame="robot", center=[0.1, 0.1]) / scales, -1, 1)
    np.testing.assert_allclose(scaled_inputs(params, *args, frame="robot", center=[0.1, 0.1]), elsewhere, atol=1e-12)
    assert not np.allclose(expected, elsewhere)


def test_scaled_inputs_divide_by_the_fixed_ranges_and_clip():
    params = CableParams(n_robots=3)
    obj, vel, target = np.array([[0.1, 0.0]]), np.array([[0.5, -0.03]]), np.array([[0.0, 0.0]])
    x = scaled_inputs(params, params.robots, obj, vel, target, frame="world")[0, 0]
    np.testing.assert_allclose(
        x, [(math.sqrt(0.26) - 0.5) / 0.5, math.atan2(0.05, 0.25) / (math.pi / 2), 1.0, -0.15], atol=1e-12
    )


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_phi_of_opposite_directions_is_plus_pi(side):
    """Object and target on opposite sides of the robot: phi = +pi, whichever sign the zero
    cross product has (arctan2(-0.0, -1) is -pi)."""
    robots = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    x = raw_inputs(robots, np.array([[-0.1 * side, 0.0]]), np.zeros((1, 2)), np.array([[0.1 * side, 0.0]]))
    assert x[0, 0, 1] == math.pi


def test_robot_frame_faces_the_given_center():
    """Robot at (0.3, 0), center (0, 0.4): radial = (-0.6, 0.8), tangential = (-0.8, -0.6)."""
    robots = np.array([[0.3, 0.0], [-0.5, 0.5], [-0.5, -0.5]])
    x = raw_inputs(
        robots,
        np.zeros((1, 2)),
        np.array([[0.1, 0.2]]),
        np.array([[0.0, 0.1]]),
        frame="robot",
        center=np.array([0.0, 0.4]),
    )
    np.testing.assert_allclose(x[0, 0, 2:], [-0.06 + 0.16, -0.08 - 0.12], atol=1e-12)
    batched = raw_inputs(
        robots,
        np.zeros((2, 2)),
        np.array([[0.1, 0.2]] * 2),
        np.array([[0.0, 0.1]] * 2),
        frame="robot",
        center=np.array([[0.0, 0.4], [0.0, 0.0]]),
    )
    np.testing.assert_allclose(batched[0], x[0], atol=1e-12)
    np.testing.assert_allclose(batched[1, 0, 2:], [-0.1, -0.2], atol=1e-12)  # center at the origin: axes -x, -y


# -- dead motors ------------------------------------------------------------------------------------


def test_dead_motor_mask_marks_exactly_the_named_robots():
    mask = rollout.dead_mask(5, [1, 3], 4)
    assert mask.dtype == bool and mask.shape == (4, 5)
    np.testing.assert_array_equal(mask, np.tile([False, True, False, True, False], (4, 1)))


def test_a_dead_motor_lets_its_cable_creep_out():
    """At 0 V a spool cannot hold the home tension (it needs the hold voltage), so the dead
    robot's cable pays out and the object drifts away from that robot."""
    params = CableParams(n_robots=3).with_episode(2.0)
    policy = DecentralisedPolicy(
        [type("Hold", (), {"act": lambda self, x: np.full(len(x), params.hold_voltage)})()] * 3
    )
    dead = rollout.dead_mask(3, [0], 1)
    healthy = episodes(params, policy, [[0.0, 0.0]], record=True).trajectories
    failed = episodes(params, policy, [[0.0, 0.0]], dead=dead, record=True).trajectories
    assert np.all(failed["volts"][0, :, 0] == 0.0) and np.all(failed["volts"][0, :, 1:] == params.hold_voltage)
    np.testing.assert_allclose(healthy["obj_pos"][0, -1], 0.0, atol=1e-9)  # held still
    away = -params.robots[0] / np.linalg.norm(params.robots[0])
    assert failed["obj_pos"][0, -1] @ away > 0.01
    assert failed["tension"][0, -1, 0] < healthy["tension"][0, -1, 0] - 1.0  # N


def test_cli_disable_robot_changes_the_result(tmp_path):
    params = CableParams(n_robots=3)
    save_targets(tmp_path / "t.json", scenario_set(params, "test", 3))
    costs = []
    for extra in ([], ["--disable-robot", "0"]):
        out = tmp_path / f"e{len(extra)}.json"
        argv = [
            "evaluate",
            "--method",
            "baseline",
            "--robots",
            "3",
            "--backend",
            "twin",
            "--targets",
            str(tmp_path / "t.json"),
            "--json",
            str(out),
            *extra,
        ]
        assert cli.main(argv) == 0
        report = json.loads(out.read_text())
        costs.append(report["mean_cost"])
    assert report["disabled_robots"] == [0] and costs[1] > costs[0] + 0.05


# -- the learners -----------------------------------------------------------------------------------


def test_tournament_prefers_lower_cost():
    rng = np.random.default_rng(0)
    costs = np.arange(10.0)
    winners = gfs.tournament(costs, rng, 4000, 2)
    assert abs(costs[winners].mean() - 2.85) < 0.15  # E[min of two uniform draws from 0..9] = 2.85
    assert np.all(gfs.tournament(costs, rng, 50, 60) == 0)  # 60 entrants: the best is (nearly) always there


def test_next_generation_keeps_the_lowest_cost_teams_first():
    cfg = gfs.GAConfig(robots=3, population=6, elite=2)
    pop = gfs.random_teams(np.random.default_rng(1), 6, 3)
    costs = np.array([5.0, 0.5, 3.0, 0.1, 9.0, 2.0])
    nxt = gfs.next_generation(pop, costs, cfg, np.random.default_rng(2))
    np.testing.assert_array_equal(nxt[:2], pop[[3, 1]])


def _table_policy(cfg, params, tables):
    actions = ql.greedy_table(cfg, tables)
    edges, levels = ql.bin_edges(cfg, params), ql.volt_levels(cfg, params)
    return DecentralisedPolicy(
        [ql.TableController(a, edges, levels, params.hold_voltage) for a in actions], frame=cfg.frame
    )


def test_q_learning_improves_over_its_initial_policy():
    """400 episodes of 2 s: the greedy tables bring the object nearer its training targets than
    the initial tables (every state untried: hold), which leave it at the start."""
    params = CableParams(n_robots=3).with_episode(2.0)
    cfg = ql.QConfig(scenarios=4, episodes=400, batch=100, min_visits=1, seed=0, outside_weight=0.0)  # Eqn 3 alone
    targets = scenario_set(params, "train", cfg.scenarios)
    before = episodes(params, _table_policy(cfg, params, ql.Tables.empty(cfg, params)), targets)
    after = episodes(params, _table_policy(cfg, params, ql.train(params, cfg, progress=False)), targets)
    np.testing.assert_allclose(before.sse, np.linalg.norm(targets, axis=1), atol=1e-6)
    assert after.cost.mean() < 0.9 * before.cost.mean()
    assert after.sse.mean() < 0.8 * before.sse.mean()


def test_q_learning_reward_is_progress_toward_the_target():
    """Eqn 3 on one batch: reeling robot 0 in moves the object toward it; with the target on
    that side the summed reward is positive, with the target opposite it is negative."""
    params = CableParams(n_robots=3).with_episode(0.4)
    offsets = np.asarray(ql.QConfig().volt_offsets)
    reel_in = int(np.argmax(offsets))
    cfg = ql.QConfig(
        scenarios=1,
        episodes=2,
        batch=2,
        slew=None,
        eps_start=0.0,
        eps_end=0.0,
        volt_offsets=tuple(offsets),
        outside_weight=0.0,
    )
    tables = ql.Tables.empty(cfg, params)
    tables.q[0, :, reel_in] = 1.0  # robot 0's greedy action: reel in at full voltage
    toward = 0.1 * params.robots[0] / np.linalg.norm(params.robots[0])
    returns = ql.run_batch(
        cfg, params, tables, BatchEnv(params, 2, frame=cfg.frame), np.stack([toward, -toward]), eps=0.0
    )
    assert returns[0] > 0.005 and returns[1] < -0.005


# -- the shipped controllers still score what the study (and so the README) reports -----------------


@pytest.mark.parametrize("method, n", [("gfs", 3), ("qlearn", 3), ("gfs", 5), ("qlearn", 5)])
def test_shipped_controllers_score_as_the_study_says(method, n):
    """The first 5 test targets on the twin (equal to MuJoCo to 1e-9 m): each succeeds, as in
    the README's 100/100, and arrives when renders/study.json (MuJoCo) says it did."""
    study = json.loads((ROOT / "renders" / "study.json").read_text())
    row = next(r for r in study["results"]["comparison"] if (r["method"], r["n_robots"]) == (method, n))
    params = CableParams(n_robots=n)
    ep = episodes(params, load_policy(method, params), scenario_set(params, "test")[:5], backend="twin")
    assert ep.success.all()
    np.testing.assert_allclose(ep.arrival_time, row["arrival_times"][:5], atol=0.0015)
