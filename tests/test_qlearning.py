"""Q-learning: the Eqn 4 update, distillation, controller files and resumable training."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_mj.cli import main
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import save_controller
from cable_mj.methods.qlearn import learner as ql
from cable_mj.physics.params import CableParams

ALPHA, GAMMA = 0.1, 0.9


def update(q, s, a, r, s_next, terminal=None, beta=ALPHA):
    """Run the kernel on hand-made transitions of a one-robot table."""
    s, a, s_next = (np.asarray(v, dtype=np.int64)[:, None] for v in (s, a, s_next))
    batch = len(s)
    terminal = np.zeros(batch, bool) if terminal is None else np.asarray(terminal)
    visits, input_sum = np.zeros(q.shape, np.int64), np.zeros(q.shape[:2] + (4,))
    ql.q_update(
        q,
        visits,
        input_sum,
        s,
        a,
        np.asarray(r, float),
        s_next,
        np.ones((batch, 1, 4)),
        terminal,
        np.ones(batch, bool),
        ALPHA,
        beta,
        GAMMA,
    )
    return visits


def test_eqn4_on_a_hand_example():
    q = np.zeros((1, 3, 2))
    q[0, 1] = [0.5, 2.0]
    update(q, s=[0], a=[1], r=[0.3], s_next=[1])
    assert q[0, 0, 1] == (1 - ALPHA) * 0.0 + ALPHA * (0.3 + GAMMA * 2.0)
    assert np.count_nonzero(q) == 3


def test_terminal_transition_does_not_bootstrap():
    q = np.zeros((1, 2, 2))
    q[0, 1] = [5.0, 5.0]
    update(q, s=[0], a=[0], r=[-1.0], s_next=[1], terminal=[True])
    assert q[0, 0, 0] == ALPHA * -1.0


def test_duplicate_transitions_in_a_batch_apply_one_after_another():
    q = np.zeros((1, 2, 2))
    visits = update(q, s=[0, 0], a=[1, 1], r=[1.0, 0.5], s_next=[0, 0])
    first = ALPHA * 1.0  # max Q(s'=0) is still 0
    second = (1 - ALPHA) * first + ALPHA * (0.5 + GAMMA * first)  # sees the first update
    assert q[0, 0, 1] == second
    assert visits[0, 0, 1] == 2


def test_hysteretic_learns_bad_news_slowly():
    q = np.full((1, 1, 1), 1.0)
    update(q, s=[0], a=[0], r=[-1.0], s_next=[0], terminal=[True], beta=0.01)
    assert q[0, 0, 0] == pytest.approx(1.0 - 0.01 * 2.0)


def test_state_index_uses_every_bin_and_fine_rho_bins_near_zero():
    cfg, params = ql.QConfig(), CableParams()
    edges = ql.bin_edges(cfg, params)
    x = np.random.default_rng(0).uniform(-1, 1, size=(20000, 4))
    rows = ql.state_index(x, edges)
    assert rows.min() >= 0 and rows.max() < ql.n_states(edges)
    assert np.isclose(edges[0][len(edges[0]) // 2] * params.rho_scale, 0.003)  # 3 mm, first edge above 0


def test_table_rows_and_greedy_levels_are_numpys():
    """The kernels against the numpy they replaced: searchsorted bins (inputs on the edges, NaN)
    and argmax over the hold-first order (ties to the first, NaN as the maximum)."""
    cfg, params = ql.QConfig(), CableParams(n_robots=5)
    edges, order = ql.bin_edges(cfg, params), ql.hold_first(cfg)
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (300, 5, 4))
    x[:50, :, 0] = rng.choice(edges[0], (50, 5))  # exactly on an edge: the bin above
    x[50, 0] = np.nan
    expected = np.zeros(x.shape[:-1], np.int64)
    for k, e in enumerate(edges):
        expected = expected * (len(e) + 1) + np.searchsorted(e, x[..., k], side="right")
    np.testing.assert_array_equal(ql.state_index(x, edges), expected)

    q = rng.integers(0, 3, (5, ql.n_states(edges), len(cfg.volt_offsets))).astype(float)  # many ties
    q[0, 0, 4] = np.nan
    s = rng.integers(0, ql.n_states(edges), (300, 5))
    s[0, 0] = 0
    expected = order[np.argmax(q[np.arange(5)[None], s][..., order], axis=-1)]
    np.testing.assert_array_equal(ql.greedy(q, s, order), expected)


def greedy_at(levels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, s, order): one state per robot whose greedy level is ``levels[i]`` (9 levels)."""
    q = np.zeros((len(levels), 1, 9))
    q[np.arange(len(levels)), 0, levels] = 1.0
    return q, np.zeros((2000, len(levels)), dtype=np.int64), np.arange(9)


def test_exploration_only_steps_to_a_neighbouring_level():
    q, s, order = greedy_at([0, 4, 8])
    taken = np.empty_like(s)
    ql.behaviour(q, s, order, *ql.exploration(np.random.default_rng(0), 0.5, s.shape), 9, -1, np.zeros_like(s), taken)
    assert np.all(np.abs(taken - [0, 4, 8]) <= 1) and taken.min() >= 0 and taken.max() <= 8
    assert 0.4 < np.mean(taken[:, 1] != 4) < 0.6
    assert 0.4 < np.mean(taken[:, 1][taken[:, 1] != 4] == 5) < 0.6  # either side alike


@pytest.mark.parametrize("slew", [None, 0, 1, 3])
def test_behaviour_is_the_numpy_composition_on_the_same_draws(slew):
    """One kernel for greedy, exploration and slew: the levels numpy's argmax, where and clip
    give on the same two draws per robot (a uniform, then a side), so a seed's run is unchanged."""
    rng = np.random.default_rng(3)
    q = rng.integers(0, 3, (4, 50, 9)).astype(float)
    s = rng.integers(0, 50, (300, 4))
    previous = rng.integers(0, 9, (300, 4))
    order = np.argsort(np.abs(np.arange(9) - 4), kind="stable")
    taken = np.empty_like(s)
    draws = ql.exploration(np.random.default_rng(5), 0.3, s.shape)
    ql.behaviour(q, s, order, *draws, 9, -1 if slew is None else slew, previous, taken)
    draws = np.random.default_rng(5)
    explores = draws.random(s.shape) < 0.3
    step = np.where(explores, np.array([-1, 1])[draws.integers(0, 2, size=s.shape)], 0)
    expected = np.minimum(np.maximum(ql.greedy(q, s, order) + step, 0), 8)
    if slew is not None:
        expected = np.clip(expected, previous - slew, previous + slew)
    np.testing.assert_array_equal(taken, expected)


def python_loop(cfg, params, tables, env, targets, eps, episode_kwargs):
    """run_batch as a Python loop over BatchEnv.step, one period at a time: what its compiled
    loop must reproduce."""
    from cable_mj.methods.objective import step_reward

    edges, levels, order = ql.bin_edges(cfg, params), ql.volt_levels(cfg, params), ql.hold_first(cfg)
    beta = cfg.beta if cfg.variant == "hysteretic" else cfg.alpha
    x = env.reset(targets, **episode_kwargs)
    s, live, returns = ql.state_index(x, edges), np.ones(len(targets), bool), np.zeros(len(targets))
    previous = np.full(s.shape, order[0])
    for _ in range(params.n_control_steps):
        a = np.empty_like(s)
        slew = -1 if cfg.slew is None else cfg.slew
        ql.behaviour(tables.q, s, order, *ql.exploration(tables.rng, eps, s.shape), len(levels), slew, previous, a)
        previous = a
        x_next, progress, _, info = env.step(levels[a])
        s_next = ql.state_index(x_next, edges)
        reward = step_reward(progress, info["inside"], cfg.outside_weight, params.n_control_steps)
        r = np.where(info["broken"], -cfg.break_penalty, reward)
        ql.q_update(
            tables.q,
            tables.visits,
            tables.input_sum,
            s,
            a,
            r,
            s_next,
            x,
            info["broken"],
            live,
            *(cfg.alpha, beta, cfg.gamma),
        )
        returns += np.where(live, r, 0.0)
        live &= ~info["broken"]
        x, s = x_next, s_next
    return returns


@pytest.mark.parametrize(
    "task, settings, break_length",
    [
        ("reach", {"slew": None}, 2.0),
        ("reach-random", {"variant": "hysteretic", "outside_weight": 2.0, "frame": "world"}, 1.52),
    ],
)
def test_the_compiled_training_loop_is_a_loop_over_step(task, settings, break_length):
    """Two batches of reach-random's draws (per-row physics, delays, sensor noise) on cables that
    break, or of plain reach: the same returns, visits and Q-values as the Python loop,
    and the same generator state after, to the bit (both loops take the angle from libm's atan2)."""
    from cable_mj.envs.batch import BatchEnv
    from cable_mj.envs.tasks import get_task, standard_episodes

    params = CableParams(n_robots=3, episode_s=2.0, hold_s=0.5, break_length=break_length)
    cfg = ql.QConfig(task=task, scenarios=8, batch=4, seed=3, **settings)
    targets, draw = standard_episodes(get_task(task), params, "train", cfg.scenarios)
    compiled, looped = ql.Tables.empty(cfg, params), ql.Tables.empty(cfg, params)
    for rows in (np.arange(4), np.arange(4, 8)):
        runs = []
        for tables, run in ((compiled, ql.run_batch), (looped, python_loop)):
            env = BatchEnv(params, 4, frame=cfg.frame)
            runs.append(run(cfg, params, tables, env, targets[rows], 0.3, ql._reset_rows(draw, rows, tables.rng)))
        np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(compiled.visits, looped.visits)
    full = 2 * 4 * 3 * params.n_control_steps  # transitions had no cable broken
    assert (compiled.visits.sum() < full) == (break_length < 2.0)
    np.testing.assert_array_equal(compiled.q, looped.q)
    np.testing.assert_array_equal(compiled.input_sum, looped.input_sum)
    assert compiled.rng.random() == looped.rng.random()


def test_config_rejects_unknown_variant():
    with pytest.raises(CableMJError, match="variant"):
        ql.QConfig(variant="double")


def simple_tables(cfg, params):
    """Tables whose greedy level is two below hold, hold, or two above as rho < -5 cm, near 0,
    > 5 cm; every state visited just enough to count, at its bin centre."""
    edges = ql.bin_edges(cfg, params)
    tables = ql.Tables.empty(cfg, params)
    grids = np.meshgrid(
        *[np.convolve(np.concatenate([[-1], e, [1]]), [0.5, 0.5], "valid") for e in edges], indexing="ij"
    )
    centres = np.stack([g.ravel() for g in grids], axis=1)
    offsets = np.asarray(cfg.volt_offsets)
    hold = np.flatnonzero(offsets == 0)[0]
    best = np.select([centres[:, 0] < -0.1, centres[:, 0] > 0.1], [hold - 2, hold + 2], hold)
    tables.q[:, np.arange(len(best)), best] = 1.0
    tables.visits[:] = cfg.min_visits // len(offsets) + 1
    tables.input_sum[:] = centres * tables.visits[0].sum(-1)[:, None]
    return tables, centres, best


def test_distillation_reproduces_a_simple_table():
    cfg, params = ql.QConfig(lr=0.03, max_epochs=800), CableParams()
    tables, centres, best = simple_tables(cfg, params)
    x, y = ql.dataset(cfg, params, tables, robot=0)
    assert np.allclose(x, centres) and len(x) == ql.n_states(ql.bin_edges(cfg, params))
    weights, report = ql.fit_network(cfg, x, y, seed=0)
    net = ql.NetworkController(weights, params.max_voltage)
    wanted = ql.volt_levels(cfg, params)[best]
    assert np.sqrt(np.mean((net.act(x) - wanted) ** 2)) < 0.6  # volts; the levels are 1.5 V apart
    pulls = np.abs(x[:, 0]) > 0.1
    assert np.array_equal(np.sign(net.act(x) - params.hold_voltage)[pulls], np.sign(x[pulls, 0]))
    assert report["samples"] == len(x)


def test_save_load_round_trip(tmp_path):
    cfg, params = ql.QConfig(max_epochs=50), CableParams()
    tables, centres, _ = simple_tables(cfg, params)
    weights, reports = ql.distil(cfg, params, tables)
    path = tmp_path / "q3.json"
    ql.save_run(path, cfg, params, tables, weights, reports)
    policy = ql.policy_from_file(path, params)
    inputs = np.repeat(centres[:50, None, :], params.n_robots, axis=1)
    direct = np.stack([ql.NetworkController(w, 12.0).act(inputs[:, i]) for i, w in enumerate(weights)], axis=1)
    assert np.array_equal(policy(inputs), direct) and policy.frame == cfg.frame
    table = ql.table_policy_from_file(path, params)
    assert np.allclose(table(inputs)[:, 0], ql.volt_levels(cfg, params)[ql.greedy_table(cfg, tables)[0, :50]])
    meta = json.loads(path.read_text())["metadata"]
    assert meta["config"] == cfg.to_dict() and meta["result"]["dataset_size"] == [len(centres)] * 3


def test_loading_errors(tmp_path):
    cfg, params = ql.QConfig(max_epochs=5), CableParams()
    tables, _, _ = simple_tables(cfg, params)
    path = tmp_path / "q3.json"
    ql.save_run(path, cfg, params, tables, *ql.distil(cfg, params, tables))
    with pytest.raises(CableMJError, match="trained for 3 robots, not 5"):
        ql.policy_from_file(path, CableParams(n_robots=5))
    with pytest.raises(CableMJError, match="trained for 3 robots, not 5"):
        ql.table_policy_from_file(path, CableParams(n_robots=5))
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text(path.read_text()[:100])
    with pytest.raises(CableMJError, match="corrupt"):
        ql.policy_from_file(corrupt, params)
    other = save_controller(tmp_path / "gfs.json", "gfs", 3, {}, {})
    with pytest.raises(CableMJError, match="not 'qlearn'"):
        ql.policy_from_file(other, params)
    malformed = save_controller(tmp_path / "bad.json", "qlearn", 3, {"frame": "world"}, {})
    with pytest.raises(CableMJError, match="under .systems."):
        ql.policy_from_file(malformed, params)
    doc = json.loads(path.read_text())
    doc["controller"]["systems"][0]["w1"] = doc["controller"]["systems"][0]["w1"][:3]
    truncated = save_controller(tmp_path / "short.json", "qlearn", 3, doc["controller"], {})
    with pytest.raises(CableMJError, match="do not fit 4-H-1"):
        ql.policy_from_file(truncated, params)


TINY = dict(scenarios=3, episodes=6, batch=2, checkpoint_every=1)


def tiny_params():
    return CableParams().with_episode(0.2)  # 10 control steps


def test_resume_matches_an_uninterrupted_run(tmp_path, monkeypatch):
    """Killed after the third batch (episodes 0-3 done, one learning-curve block of 4 closed),
    resumed: the same tables, generator and learning curve (a point at 4 and at the end)."""
    params, cfg = tiny_params(), ql.QConfig(**{**TINY, "curve_every": 4, "validation": 2})
    whole = ql.train(params, cfg, checkpoint=tmp_path / "whole.npz", progress=False)
    curve = ql.learning_curve(cfg, whole)
    assert curve["x"] == "episodes" and curve["episodes"] == [4, 6] and curve["sizes"]["validation"] == 2
    assert all(len(curve[name]) == 2 for name in ql.CURVE)

    real, calls = ql.run_batch, []

    def killed_on_third_batch(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(ql, "run_batch", killed_on_third_batch)
    with pytest.raises(KeyboardInterrupt):
        ql.train(params, cfg, checkpoint=tmp_path / "part.npz", progress=False)
    monkeypatch.setattr(ql, "run_batch", real)
    assert ql.load_checkpoint(tmp_path / "part.npz", cfg, params).episode == 4
    resumed = ql.train(params, cfg, checkpoint=tmp_path / "part.npz", resume=True, progress=False)
    assert resumed.episode == whole.episode == 6
    for name in ("q", "visits", "input_sum"):
        assert np.array_equal(getattr(resumed, name), getattr(whole, name))
    assert resumed.rng.bit_generator.state == whole.rng.bit_generator.state
    assert ql.learning_curve(cfg, resumed) == curve


def test_resume_refuses_other_settings(tmp_path):
    params = tiny_params()
    ql.train(params, ql.QConfig(**TINY), checkpoint=tmp_path / "c.npz", progress=False)
    with pytest.raises(CableMJError, match="different settings"):
        ql.train(params, ql.QConfig(**{**TINY, "seed": 1}), checkpoint=tmp_path / "c.npz", resume=True)
    with pytest.raises(CableMJError, match="no checkpoint"):
        ql.train(params, ql.QConfig(**TINY), checkpoint=tmp_path / "missing.npz", resume=True)


def test_cli_trains_and_writes_a_loadable_controller(tmp_path, capsys):
    out = tmp_path / "q.json"
    assert main(["train", "qlearn", "--robots", "3", "--episodes", "10", "--scenarios", "2", "--out", str(out)]) == 0
    policy = ql.policy_from_file(out, CableParams())
    assert policy(np.zeros((4, 3, 4))).shape == (4, 3)
    assert (
        main(
            [
                "train",
                "qlearn",
                "--robots",
                "3",
                "--episodes",
                "10",
                "--scenarios",
                "2",
                "--seed",
                "1",
                "--out",
                str(out),
                "--resume",
            ]
        )
        == 2
    )
    assert "different settings" in capsys.readouterr().err


def test_the_reward_charges_time_outside_the_radius():
    """Eqn 3 alone, minus the outside term's share of the period (cable_mj.methods.objective)."""
    from cable_mj.methods.objective import step_reward

    params = CableParams(n_robots=3)
    progress, inside = np.array([0.01, 0.01, 0.0]), np.array([1.0, 0.0, 0.5])
    r = step_reward(progress, inside, 2.0, params.n_control_steps)
    np.testing.assert_allclose(r, [0.01, 0.01 - 2.0 / 1000, -1.0 / 1000])
    np.testing.assert_array_equal(step_reward(progress, inside, 0.0, params.n_control_steps), progress)
    assert step_reward(0.01, 0.0, 2.0, params.n_control_steps) == r[1]  # a period at a time, as training takes it


def test_a_task_trains_on_its_draws(tmp_path):
    """--task reach-random: the run's scenarios carry the task's physics; the metadata says which task."""
    out = tmp_path / "q.json"
    assert (
        main(
            [
                "train",
                "qlearn",
                "--robots",
                "3",
                "--task",
                "reach-random",
                "--episodes",
                "4",
                "--batch",
                "2",
                "--scenarios",
                "2",
                "--validation",
                "2",
                "--min-visits",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    meta = json.loads(out.read_text())["metadata"]
    assert meta["task"] == "reach-random" and meta["params"]["workspace_scale"] == 0.9
    assert meta["command"].startswith("cable-mj train qlearn --robots 3 --task reach-random")
    assert meta["learning_curve"]["episodes"] == [4] and meta["training_cpu_s"] > 0
