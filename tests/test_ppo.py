"""IPPO: the deployed controller is the trained actor, the update moves it the right way,
training checkpoints, resumes and writes a controller file every loop can load."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from cable_mj.cli import main
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.target_sets import scenario_set
from cable_mj.errors import CableMJError
from cable_mj.methods.memory import MemoryController, feature_count
from cable_mj.methods.ppo import actor
from cable_mj.methods.ppo import learner as ppo
from cable_mj.physics.params import CableParams

#: A run that takes a few seconds: 3 updates of 8 envs x 8 periods per team size.
TINY = dict(num_envs=8, num_steps=8, minibatch_size=64, eval_every=2, val_targets=2, checkpoint_every=1)


def tiny(**changes) -> ppo.PPOConfig:
    cfg = {**TINY, "robots": [3], "total_env_steps": 3 * 64, **changes}
    return ppo.PPOConfig(**cfg)


def test_the_numpy_controller_is_the_actor_mean():
    torch.manual_seed(0)
    agent = ppo.Agent(tiny())
    with torch.no_grad():
        agent.actor[-1].weight.mul_(300.0)  # large outputs, so clipping is exercised too
    params = CableParams(n_robots=3)
    x = np.random.default_rng(0).uniform(-1, 1, (500, 4))
    with torch.no_grad():
        mean = agent.actor(torch.tensor(x, dtype=torch.float32)).numpy()[:, 0]
    expected = np.clip(params.hold_voltage + params.max_voltage * mean, -12, 12)
    got = actor.PPOController(ppo.actor_weights(agent), params).act(x)
    np.testing.assert_allclose(got, expected, atol=1e-4)
    assert (np.abs(got) == 12).any() and (np.abs(got) < 12).any()


def test_scoring_a_shipped_ppo_controller_does_not_import_torch():
    """The deployed actor is numpy (cable_mj.methods.ppo.actor): every process that scores or films
    a PPO controller (the study's workers, evaluate) skips importing torch."""
    code = (
        "import sys\nfrom cable_mj.methods import load_policy\nfrom cable_mj.physics.params import CableParams\n"
        "import numpy as np\nfor m in ('ppo', 'ppo-shared'):\n"
        "    load_policy(m, CableParams(n_robots=5))(np.zeros((2, 5, 4)))\nprint('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_each_robot_acts_on_its_own_row_only():
    torch.manual_seed(1)
    params = CableParams(n_robots=5)
    policy = actor.team_policy(ppo.actor_weights(ppo.Agent(tiny())), params)
    x = np.random.default_rng(1).uniform(-1, 1, (7, 5, 4))
    y = x.copy()
    y[:, 2] = 0.0
    a, b = policy(x), policy(y)
    np.testing.assert_array_equal(np.delete(a, 2, axis=1), np.delete(b, 2, axis=1))
    assert not np.allclose(a[:, 2], b[:, 2])


def test_an_update_makes_actions_with_positive_advantage_likelier():
    torch.manual_seed(2)
    torch.set_num_threads(1)
    cfg = tiny(update_epochs=20, minibatch_size=512)
    agent = ppo.Agent(cfg)
    obs = torch.rand(512, 4) * 2 - 1
    with torch.no_grad():
        act, logp, _, value = agent.act(obs)
        mean_before = agent.actor(obs).squeeze(-1)
    adv = torch.sign(act - mean_before)  # reward commands above the current mean
    optimiser = torch.optim.Adam(agent.parameters(), lr=1e-3)
    batch = (obs, obs, act, logp, adv, value + adv, value, obs, torch.zeros(512))
    ppo.ppo_update(agent, optimiser, batch, cfg, torch.Generator().manual_seed(0))
    with torch.no_grad():
        assert (agent.actor(obs).squeeze(-1) - mean_before).mean() > 0


def test_the_smoothness_loss_damps_the_response_within_an_episode_only():
    torch.manual_seed(3)
    torch.set_num_threads(1)
    cfg = tiny(update_epochs=50, minibatch_size=512)
    agent = ppo.Agent(cfg)
    with torch.no_grad():
        agent.actor[-1].weight.mul_(100.0)  # a jumpy actor to start from
    obs = torch.rand(512, 4) * 2 - 1
    following = obs + 0.2 * torch.randn(512, 4)
    same = (torch.arange(512) % 2 == 0).float()  # odd rows: the next observation starts a new episode

    def jumps():
        with torch.no_grad():
            d = (agent.mean(following) - agent.mean(obs)).abs()
        return d[same == 1].mean().item(), d[same == 0].mean().item()

    before = jumps()
    with torch.no_grad():
        act, logp, _, value = agent.act(obs)
    optimiser = torch.optim.Adam(agent.parameters(), lr=1e-3)
    batch = (obs, obs, act, logp, torch.zeros(512), value, value, following, same)
    ppo.ppo_update(agent, optimiser, batch, cfg, torch.Generator().manual_seed(0))
    after = jumps()
    assert after[0] < 0.5 * before[0]  # pairs in one episode: damped
    assert after[1] > after[0]  # pairs across an episode end are not what the loss counts


def test_training_checkpoints_resumes_and_saves_a_controller(tmp_path, monkeypatch):
    ckpt, out = tmp_path / "run.ckpt.npz", tmp_path / "ppo3.json"
    cfg = tiny(total_env_steps=5 * 64)
    save = ppo.save_checkpoint

    def killed_after_three(path, cfg, agent, optimiser, run):
        save(path, cfg, agent, optimiser, run)
        if run.update == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(ppo, "save_checkpoint", killed_after_three)
    with pytest.raises(KeyboardInterrupt):
        ppo.train(cfg, checkpoint=ckpt, progress=False)
    monkeypatch.setattr(ppo, "save_checkpoint", save)
    with pytest.raises(CableMJError, match="different settings"):
        ppo.train(tiny(), checkpoint=ckpt, resume=True, progress=False)
    run, _ = ppo.train(cfg, checkpoint=ckpt, resume=True, progress=False)
    assert run.update == 5 and [p["update"] for p in run.curve] == [2, 4, 5]
    stagger = cfg.num_envs * 1000  # the staggered starts, once per (re)start
    assert run.env_steps == 5 * cfg.steps_per_update + 2 * stagger
    ppo.save_run(out, cfg, run, "python -m cable_mj.methods.ppo.learner --test")
    doc = json.loads(out.read_text())
    assert doc["kind"] == "ppo" and doc["n_robots"] == 3
    meta = doc["metadata"]
    assert meta["command"] == "python -m cable_mj.methods.ppo.learner --test" and meta["env_steps"] == run.env_steps
    assert meta["training_cpu_s"] > 0 and meta["learning_curve"][-1]["env_steps"] == run.env_steps
    params = CableParams(n_robots=3)
    episodes = run_episodes(params, actor.policy_from_file(out, params), scenario_set(params, "test", 2))
    assert summarize(episodes)["n"] == 2
    with pytest.raises(CableMJError, match="trained for 3 robots, not 5"):
        actor.policy_from_file(out, CableParams(n_robots=5))


def test_several_team_sizes_make_a_controller_for_any_team(tmp_path):
    cfg = tiny(robots=[3, 4], total_env_steps=2 * 128)
    run, _ = ppo.train(cfg, progress=False)
    out = tmp_path / "shared.json"
    ppo.save_run(out, cfg, run, "test")
    assert json.loads(out.read_text())["n_robots"] is None
    assert set(run.curve[-1]["val_per_team"]) == {3, 4}
    policy = actor.policy_from_file(out, CableParams(n_robots=7))
    assert policy.n_robots == 7 and policy.frame == "robot"


def test_the_saved_network_can_be_picked_on_other_tasks_validation_episodes(monkeypatch):
    """``validate_on``: every named task's validation episodes score each evaluation (its share
    recorded per task), and the pick is the best over all of them; training is untouched."""
    cfg = tiny(robots=[3], validate_on=("reach", "reach-heavy"))
    assert cfg.validation_tasks == ("reach", "reach-heavy") and tiny().validation_tasks == ("reach",)
    asked = []
    real = ppo.standard_episodes
    monkeypatch.setattr(ppo, "standard_episodes", lambda task, *a, **k: asked.append(task.name) or real(task, *a, **k))
    run, _ = ppo.train(cfg, progress=False)
    point = run.curve[-1]
    assert point["val_of"] == 2 * 2 and set(point["val_per_task"]) == {"reach", "reach-heavy"}
    assert point["val_successes"] == sum(team[3] for team in point["val_per_task"].values()) == point["val_per_team"][3]
    assert asked[:2] == ["reach", "reach-heavy"]
    plain, _ = ppo.train(tiny(robots=[3]), progress=False)
    assert run.env_steps == plain.env_steps and "val_per_task" not in plain.curve[-1]
    for key in ("action_std", "pg_loss", "v_loss"):
        assert point[key] == plain.curve[-1][key]  # the same updates: validation draws nothing of training's


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"validate_on": ("reach", "nope")}, "unknown task 'nope'"),
        ({"validate_on": ("reach", "reach")}, "validate_on must name distinct tasks"),
        ({"validate_on": ("reach-fast",), "physics": (("noload_speed", 0.5),)}, "task 'reach-fast' fixes noload_speed"),
    ],
)
def test_a_bad_validation_task_is_a_one_line_error(changes, message):
    with pytest.raises(CableMJError, match=message):
        tiny(**changes)


def _trained_file(tmp_path, cfg: ppo.PPOConfig, name: str):
    """Train ``cfg`` and save its controller: the agent, the file and its document."""
    run, agent = ppo.train(cfg, progress=False)
    out = tmp_path / f"{name}.json"
    ppo.save_run(out, cfg, run, "test")
    return agent, out, json.loads(out.read_text())


def _rewritten(tmp_path, doc: dict, name: str):
    """``doc`` written to a file of its own (a damaged copy of a controller)."""
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def test_a_proprio_network_reads_its_robots_own_readings_too(tmp_path):
    """``observations="proprio"``: the network takes each robot's seven inputs, the file records
    the set, and every loop hands the loaded controller that set (its own rows only)."""
    cfg = tiny(observations="proprio", robots=[3, 4], total_env_steps=2 * 128)
    agent, out, doc = _trained_file(tmp_path, cfg, "proprio")
    assert agent.actor[0].in_features == agent.critic[0].in_features == 7
    assert doc["controller"]["observations"] == doc["metadata"]["observations"] == "proprio"
    params = CableParams(n_robots=5)
    policy = actor.policy_from_file(out, params)
    assert policy.observations == "proprio"
    x = np.random.default_rng(2).uniform(-1, 1, (6, 5, 7))
    y = x.copy()
    y[:, 1, 4:] = 0.0  # robot 1's own readings only
    a, b = policy(x), policy(y)
    np.testing.assert_array_equal(np.delete(a, 1, axis=1), np.delete(b, 1, axis=1))
    assert not np.allclose(a[:, 1], b[:, 1])
    assert summarize(run_episodes(params, policy, scenario_set(params, "test", 2)))["n"] == 2
    doc["controller"]["observations"] = ["proprio"]
    with pytest.raises(CableMJError, match="unknown observation set"):
        actor.policy_from_file(_rewritten(tmp_path, doc, "bad-set"), params)


def test_a_network_with_memory_reads_its_robots_own_history(tmp_path):
    """``memory="history"``: each robot's network reads its own memory (the student's
    :class:`~cable_mj.methods.memory.History`), cleared as its episode starts (the staggered
    starts, SameStep autoreset); the file records it and loads as a stateful controller."""
    cfg = tiny(observations="proprio", memory="history", task="reach-random", robots=[3], total_env_steps=3 * 64)
    assert cfg.inputs == feature_count()
    torch.manual_seed(4)
    agent = ppo.Agent(cfg)
    assert agent.actor[0].in_features == agent.critic[0].in_features == feature_count()
    team = ppo.Team(cfg, 3, seed=5)
    team.stagger(agent, np.random.default_rng(6))
    team.collect(agent, cfg)
    periods = team.history.periods.reshape(cfg.num_envs, 3)
    since_start = team.envs._teams.batch.steps  # every env's periods since its episode started
    assert (periods == since_start[:, None]).all() and len(set(since_start.tolist())) > 1
    assert team.buf_obs.shape[-1] == feature_count() and torch.isfinite(team.buf_obs).all()
    _, out, doc = _trained_file(tmp_path, cfg, "memory")
    assert doc["controller"]["memory"] == doc["metadata"]["memory"] == "history"
    params = CableParams(n_robots=3)
    policy = actor.policy_from_file(out, params)
    assert policy.observations == "proprio" and all(isinstance(c, MemoryController) for c in policy.controllers)
    with pytest.raises(CableMJError, match="not briefed"):
        policy(np.zeros((2, 3, 7)))
    assert summarize(run_episodes(params, policy, scenario_set(params, "test", 2)))["n"] == 2
    doc["controller"]["memory"] = "gru"
    with pytest.raises(CableMJError, match="memory must be one of none, history"):
        actor.policy_from_file(_rewritten(tmp_path, doc, "bad-memory"), params)
    doc["controller"].update(memory="history", observations="paper")
    with pytest.raises(CableMJError, match="memory history reads the proprio observations"):
        actor.policy_from_file(_rewritten(tmp_path, doc, "memory-on-paper"), params)


def test_a_privileged_critic_reads_its_episodes_physics_and_the_actor_does_not(tmp_path):
    """``critic="privileged"``: each robot's critic reads its actor's inputs and its episode's
    physics as drawn, the same for every robot of an env; a truncated episode is valued with its
    own physics, not those of the episode the autoreset drew after it; the actor, the network
    that is saved, reads the actor's inputs only."""
    cfg = tiny(task="reach-random", robots=[3], critic="privileged", physics=(("episode_s", 0.2), ("hold_s", 0.1)))
    torch.manual_seed(7)
    agent = ppo.Agent(cfg)
    assert agent.actor[0].in_features == 4 and agent.critic[0].in_features == 4 + 5
    team = ppo.Team(cfg, 3, seed=8)
    physics = team.envs.episode_physics()
    mass, speed = physics[:, 0], physics[:, 1]
    assert ((0.01 <= mass) & (mass <= 0.5) & (0.1 <= speed) & (speed <= 2.5)).all() and len(set(mass)) == cfg.num_envs
    extra = team.critic_inputs(team.obs)[..., 4:]
    assert torch.equal(extra, torch.from_numpy(ppo.physics_inputs(physics))[:, None].expand(-1, 3, -1))
    for _ in range(9):  # 10 periods of 20 ms: the 0.2 s time limit on the last
        team.step(torch.zeros(cfg.num_envs, 3))
    info = team.step(torch.zeros(cfg.num_envs, 3))[4]
    final = info["final_critic_inputs"][..., 4:]
    assert torch.equal(final, torch.from_numpy(ppo.physics_inputs(physics))[:, None].expand(-1, 3, -1))
    assert not np.array_equal(team.envs.episode_physics(), physics)  # the next episodes' draws
    team.collect(agent, cfg)
    assert team.buf_critic.shape[-1] == 9 and torch.equal(team.buf_critic[..., :4], team.buf_obs)
    _, out, doc = _trained_file(tmp_path, cfg, "privileged")
    assert doc["metadata"]["hyperparameters"]["critic"] == "privileged"
    assert len(doc["controller"]["systems"][0]["layers"][0]["w"]) == 4  # the actor: the robot's own inputs
    with pytest.raises(CableMJError, match="critic must be one of own, privileged"):
        tiny(critic="central")


def test_bad_settings_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(CableMJError, match="robots must list team sizes >= 3"):
        tiny(robots=[2])
    with pytest.raises(CableMJError, match="unknown task"):
        tiny(task="swim")
    with pytest.raises(CableMJError, match="unknown observation set"):
        tiny(observations="camera")
    with pytest.raises(CableMJError, match="memory must be one of none, history"):
        tiny(memory="window")
    with pytest.raises(CableMJError, match="memory history reads the proprio observations"):
        tiny(memory="history")
    assert main(["train", "ppo", "--robots", "2", "--out", str(tmp_path / "x.json")]) == 2
    assert "robots must list" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text(
        '{"schema": "cable_mj.controller", "schema_version": 2, "kind": "ppo", '
        '"n_robots": null, "controller": {"systems": [{"layers": [{"w": [[1]], "b": [0]}]}]}}'
    )
    with pytest.raises(CableMJError, match="do not chain"):
        actor.policy_from_file(tmp_path / "bad.json", CableParams())


def test_the_cli_trains_and_evaluates_ppo(tmp_path, capsys):
    from cable_mj import cli

    out = tmp_path / "ppo3.json"
    argv = [
        "train",
        "ppo",
        "--robots",
        "3",
        "--total-env-steps",
        "192",
        "--num-envs",
        "8",
        "--num-steps",
        "8",
        "--minibatch-size",
        "64",
        "--eval-every",
        "2",
        "--val-targets",
        "2",
        "--out",
        str(out),
    ]  # field order
    assert cli.main(argv) == 0
    meta = json.loads(out.read_text())["metadata"]
    assert meta["command"] == "cable-mj " + " ".join(argv[:-2]) + f" --out {out}"
    assert (tmp_path / "ppo3.ckpt.npz").exists()
    report = tmp_path / "eval.json"
    assert (
        cli.main(
            [
                "evaluate",
                "--method",
                "ppo",
                "--robots",
                "3",
                "--controller",
                str(out),
                "--backend",
                "twin",
                "--json",
                str(report),
            ]
        )
        == 0
    )
    assert json.loads(report.read_text())["n"] == 100
