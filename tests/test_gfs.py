"""GA training: operators keep genes valid, a killed run resumes to the same result, and
team files load back exactly or fail with a clear message."""

import dataclasses
import json

import numba
import numpy as np
import pytest

from cable_mj import methods
from cable_mj.cli import build_parser, main
from cable_mj.envs.observations import scaled_inputs
from cable_mj.envs.tasks import TASKS
from cable_mj.errors import CableMJError
from cable_mj.io.controller_files import save_controller
from cable_mj.methods.gfs import fuzzy
from cable_mj.methods.gfs import ga as gfs
from cable_mj.methods.gfs.config import TRAINER
from cable_mj.physics.params import CableParams


@pytest.fixture(autouse=True)
def one_numba_thread():
    """Tiny rollouts on a shared machine run 10x faster without parallel regions (see --threads)."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


TINY = gfs.GAConfig(robots=3, scenarios=2, validation=2, population=6, generations=4, checkpoint_every=2)


def test_mutation_and_crossover_keep_rule_genes_integers():
    rng = np.random.default_rng(0)
    pop = gfs.random_teams(rng, 20, 3)
    for _ in range(5):
        pop = gfs.mutate(gfs.crossover(pop, pop[::-1], rng, 1.0), rng, 0.5, 0.5)
    rules = pop[..., 35:]
    assert np.all(rules == np.round(rules)) and rules.min() >= 0 and rules.max() <= 4
    np.testing.assert_array_equal(fuzzy.canonical(pop), pop)
    assert np.all((pop[..., :20] >= -1) & (pop[..., :20] <= 1))


def test_crossover_copies_whole_blocks():
    rng = np.random.default_rng(1)
    a, b = np.zeros((50, 2, 116)), np.ones((50, 2, 116))
    child = gfs.crossover(a, b, rng, 1.0)
    for block in range(fuzzy.GENE_BLOCKS.max() + 1):
        part = child[..., fuzzy.GENE_BLOCKS == block]
        assert np.all(part == part[..., :1])  # one parent per block
    assert 0.3 < child.mean() < 0.7


def test_knowledge_seed_reels_in_when_rho_positive():
    params = CableParams(n_robots=3)
    x = np.zeros((3, 4))
    x[:, 0] = [-0.5, 0.0, 0.5]
    volts = fuzzy.evaluate(x, gfs.knowledge_seed(params), params.hold_voltage)
    assert volts[0] < -6 and abs(volts[1] - params.hold_voltage) < 0.01 and volts[2] > 6


def test_killed_run_resumes_to_the_same_result(tmp_path, monkeypatch):
    straight, state, meta = gfs.train(TINY, tmp_path / "a.npz", progress=False)
    calls = {"n": 0}
    real = gfs.scores

    def dies_after_three_generations(cfg, teams, scen):
        calls["n"] += len(teams) == TINY.population - TINY.elite  # the children of a generation
        if calls["n"] == 3:  # generation 3's children: generations 0-2 are done, 2 checkpointed
            raise KeyboardInterrupt
        return real(cfg, teams, scen)

    monkeypatch.setattr(gfs, "scores", dies_after_three_generations)
    with pytest.raises(KeyboardInterrupt):
        gfs.train(TINY, tmp_path / "b.npz", progress=False)
    assert gfs.load_checkpoint(tmp_path / "b.npz", TINY, CableParams(n_robots=3)).generation == 2
    monkeypatch.setattr(gfs, "scores", real)
    resumed, state2, meta2 = gfs.train(TINY, tmp_path / "b.npz", resume=True, progress=False)
    np.testing.assert_array_equal(resumed, straight)
    np.testing.assert_array_equal(state2.population, state.population)
    for name in gfs.CURVE:
        np.testing.assert_array_equal(state2.curve[name], state.curve[name])
    assert meta2["result"]["picked_generation"] == meta["result"]["picked_generation"]


def test_resume_refuses_other_settings_and_missing_file(tmp_path):
    gfs.train(dataclasses.replace(TINY, generations=1), tmp_path / "c.npz", progress=False)
    with pytest.raises(CableMJError, match="different settings.*generations"):
        gfs.train(TINY, tmp_path / "c.npz", resume=True, progress=False)
    with pytest.raises(CableMJError, match="no checkpoint"):
        gfs.train(TINY, tmp_path / "none.npz", resume=True, progress=False)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(CableMJError, match="truncated or corrupt"):
        gfs.train(TINY, tmp_path / "bad.npz", resume=True, progress=False)


@pytest.fixture
def team_file(tmp_path):
    genes = gfs.random_teams(np.random.default_rng(2), 1, 3)[0]
    path = gfs.save_team(tmp_path / "gfs3.json", genes, {"seed": 0})
    return path, genes


def test_team_file_round_trip(team_file):
    path, genes = team_file
    loaded, frame, meta = fuzzy.load_team(path, 3)
    np.testing.assert_array_equal(loaded, genes)
    assert frame == "world" and meta == {"seed": 0}
    policy = fuzzy.policy_from_file(path, CableParams(n_robots=3))
    x = np.random.default_rng(3).uniform(-1, 1, (7, 3, 4))
    expected = np.stack([fuzzy.evaluate(x[:, i], genes[i], CableParams().hold_voltage) for i in range(3)], axis=1)
    np.testing.assert_array_equal(policy(x), expected)


def test_loading_errors(team_file, tmp_path):
    path, genes = team_file
    with pytest.raises(CableMJError, match="trained for 3 robots, not 5"):
        fuzzy.load_team(path, 5)
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text(path.read_text()[:-40])
    with pytest.raises(CableMJError, match="corrupt"):
        fuzzy.load_team(corrupt, 3)
    other = save_controller(tmp_path / "q.json", "qlearn", 3, {}, {})
    with pytest.raises(CableMJError, match="'qlearn' controller, not 'gfs'"):
        fuzzy.load_team(other, 3)
    doc = json.loads(path.read_text())
    doc["controller"]["systems"][1]["output"]["out2"] = [3.0, 1.0]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(CableMJError, match="out2 must be a triangle"):
        fuzzy.load_team(tmp_path / "bad.json", 3)


def test_train_cli_is_a_subcommand_group():
    args = build_parser().parse_args(["train", "gfs", "--robots", "5", "--generations", "3", "--resume"])
    assert args.trainer == "gfs" and args.robots == 5 and args.generations == 3 and args.resume
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train"])


def parse_matlab_fis(text: str) -> tuple[dict, list[tuple[list[int], int]]]:
    """Sections' MF triangles and the rule rows of a MATLAB .fis text."""
    sets, rules, section = {}, [], None
    for line in text.splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        elif section == "Rules" and line:
            lhs, rest = line.split(",")
            rules.append(([int(v) for v in lhs.split()], int(rest.split("(")[0])))
        elif line.startswith("MF"):
            sets.setdefault(section, []).append([float(v) for v in line.split("[")[1].rstrip("]").split()])
    return sets, rules


def test_show_exports_matlab_fis_and_plots(team_file, tmp_path):
    path, genes = team_file
    assert main(["show", str(path), "--fis", str(tmp_path / "fis")]) == 0
    text = (tmp_path / "fis" / "gfs3_robot1.fis").read_text()
    assert "Type='mamdani'" in text and "NumRules=81" in text and "DefuzzMethod='centroid'" in text
    sets, rules = parse_matlab_fis(text)
    assert len(rules) == 81
    for i in range(4):
        np.testing.assert_array_equal(sets[f"Input{i + 1}"], fuzzy.input_sets(genes[1])[i])
    np.testing.assert_array_equal(sets["Output1"], fuzzy.output_sets(genes[1]))
    assert [c - 1 for _, c in rules] == fuzzy.consequents(genes[1]).tolist()
    assert [[k - 1 for k in a] for a, _ in rules] == fuzzy.RULE_ANTECEDENTS.tolist()
    png = tmp_path / "team.png"
    assert main(["show", str(path), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


# -- the shared GFS (one system for every robot, robot-frame inputs) ------------------------------


@pytest.fixture
def shared_file(tmp_path):
    genes = gfs.random_teams(np.random.default_rng(4), 1, 1)[0]
    return gfs.save_team(tmp_path / "gfs-shared.json", genes, {"seed": 0}, "robot", "gfs-shared"), genes


@pytest.mark.parametrize("n", [3, 7])
def test_shared_file_serves_any_team_with_one_controller(shared_file, n):
    path, genes = shared_file
    assert json.loads(path.read_text())["n_robots"] is None
    policy = methods.load_policy("gfs-shared", CableParams(n_robots=n), path)
    assert policy.n_robots == n and policy.frame == "robot" and policy.name == "gfs-shared"
    assert all(c is policy.controllers[0] for c in policy.controllers)
    np.testing.assert_array_equal(policy.controllers[0].genes, genes[0])


def test_robot_frame_makes_rotated_situations_give_the_same_voltage(shared_file):
    """Rotating the whole situation by one polygon step hands robot i's situation to robot i+1."""
    path, _ = shared_file
    params = CableParams(n_robots=5)
    policy = methods.load_policy("gfs-shared", params, path)
    rng = np.random.default_rng(5)
    obj, vel, target = rng.uniform(-0.1, 0.1, (3, 8, 2))
    a = 2 * np.pi / 5
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    volts = policy(scaled_inputs(params, params.robots, obj, vel, target, "robot"))
    turned = policy(scaled_inputs(params, params.robots, obj @ rot.T, vel @ rot.T, target @ rot.T, "robot"))
    np.testing.assert_allclose(np.roll(turned, -1, axis=1), volts, atol=1e-9)
    assert np.ptp(volts, axis=1).max() > 0.1  # the robots really are in different situations


def test_wrong_kind_is_a_clear_error(shared_file, team_file):
    shared, _ = shared_file
    team, _ = team_file
    with pytest.raises(CableMJError, match="'gfs' controller, not 'gfs-shared'"):
        methods.load_policy("gfs-shared", CableParams(n_robots=3), team)
    with pytest.raises(CableMJError, match="'gfs-shared' controller, not 'gfs'"):
        methods.load_policy("gfs", CableParams(n_robots=3), shared)


def test_dead_motor_and_irregular_scenarios():
    cfg = gfs.GAConfig(robots=5, shared=True, scenarios=3, dead_motor=7, irregular=2)
    params = CableParams(n_robots=5)
    (scen,) = gfs.make_scenarios(cfg, params, "train")
    layouts = np.array([p.robots for p in scen.physics])
    assert scen.targets.shape == (12, 2) and layouts.shape == (12, 5, 2)
    assert scen.dead[:3].sum() == 0 and scen.dead[10:].sum() == 0
    np.testing.assert_array_equal(np.argmax(scen.dead[3:10], axis=1), np.arange(7) % 5)
    np.testing.assert_array_equal(layouts[:10], np.broadcast_to(params.robots, (10, 5, 2)))
    assert not np.allclose(layouts[10], params.robots)
    (plain,) = gfs.make_scenarios(dataclasses.replace(cfg, dead_motor=0, irregular=0), params, "train")
    assert plain.physics is None and plain.dead is None


def test_task_scenarios_carry_the_tasks_draws():
    """reach-random: every scenario its own drawn physics, delay and seeded noise, the same on
    every call (the GA compares teams on the same episodes); validation draws differ."""
    cfg = gfs.GAConfig(robots=3, task="reach-random", scenarios=4, validation=4)
    params = TASKS["reach-random"].params(n_robots=3)
    train, again, val = (gfs.make_scenarios(cfg, params, s)[0] for s in ("train", "train", "validation"))
    masses = [p.mass for p in train.physics]
    assert len(set(masses)) == 4 and masses == [p.mass for p in again.physics]
    assert masses != [p.mass for p in val.physics]
    assert train.delay.shape == (4,) and train.noise.shape == (4,) and train.seed is not None
    np.testing.assert_array_equal(train.targets, again.targets)
    assert train.tiled(2)["physics"] == train.physics * 2


def test_final_pick_prefers_validation_successes():
    curve = {name: np.zeros(3) for name in gfs.CURVE}
    curve.update(
        train_objective=np.array([0.1, 0.3, 0.2]),
        validation_objective=np.array([0.1, 0.3, 0.25]),
        validation_successes=np.array([18, 20, 20]),
    )
    state = gfs.RunState(3, None, None, None, curve, {}, 0.0, 0.0)
    assert gfs.final_pick(state) == 2


def test_the_objective_counts_what_success_counts():
    """Two teams with the same Eqn 2 cost: the one that fails the strict test, spends longer
    outside the radius or chatters harder costs more; all weights 0 is Eqn 2 alone."""
    from cable_mj.envs.batch import Episodes
    from cable_mj.methods.objective import episode_objective

    params = CableParams(n_robots=3)
    one = np.ones(4)
    ep = Episodes(
        cost=0.5 * one,
        t_end=20 * one,
        broken=one < 0,
        arrived=one > 0,
        arrival_time=one,
        success=np.array([True, False, True, True]),
        settling_time=one,
        sse=one,
        energy_j=one,
        mean_abs_dv=np.array([0.1, 0.1, 0.1, 5.0]),
        ripple_v=one,
        rms_error=one,
        max_error=one,
        inside_fraction=np.array([0.9, 0.9, 0.5, 0.9]),
    )
    j = episode_objective(ep, params, 2.0, 1.0, 0.05)
    assert j[1] == pytest.approx(j[0] + 1.0) and j[2] == pytest.approx(j[0] + 0.8)
    assert j[3] == pytest.approx(j[0] + 0.05 * 4.9)
    np.testing.assert_array_equal(episode_objective(ep, params, 0.0, 0.0, 0.0), ep.cost)


def test_training_saves_a_learning_curve_and_the_seed_it_must_beat(tmp_path):
    _, state, meta = gfs.train(TINY, progress=False)
    curve = meta["learning_curve"]
    assert curve["x"] == "generation" and curve["generation"] == list(range(TINY.generations))
    for name in gfs.CURVE:
        assert len(curve[name]) == TINY.generations
    assert meta["result"]["seed"]["validation_successes"].endswith(f"/{TINY.validation}")
    assert meta["task"] == "reach" and meta["load_average"] is None or len(meta["load_average"]) == 3
    json.dumps(meta, allow_nan=False)


def test_tiny_shared_training_run(tmp_path):
    out = tmp_path / "gfs-shared.json"
    assert (
        main(
            [
                "train",
                "gfs",
                "--shared",
                "--robots",
                "3",
                "--scenarios",
                "1",
                "--dead-motor",
                "1",
                "--irregular",
                "1",
                "--population",
                "4",
                "--generations",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    meta = json.loads(out.read_text())["metadata"]
    assert meta["config"]["shared"] and meta["train_scenarios"] == 3 and meta["method"] == "gfs-shared"
    assert methods.load_policy("gfs-shared", CableParams(n_robots=6), out).n_robots == 6


def test_a_fully_seeded_population_has_no_random_teams():
    cfg = gfs.GAConfig(robots=3, population=6, seeded_fraction=1.0)
    pop = gfs.initial_population(cfg, CableParams(n_robots=3), np.random.default_rng(0))
    assert pop.shape == (6, 3, 116)
    np.testing.assert_array_equal(pop[0], gfs.broadcast_seed(cfg, CableParams(n_robots=3)))


def test_a_shared_gfs_trains_on_several_team_sizes(tmp_path):
    """--more-robots: one system scored on every team size's scenarios; the checkpoint resumes."""
    cfg = gfs.GAConfig(
        robots=3,
        shared=True,
        more_robots=(4,),
        scenarios=2,
        validation=2,
        population=4,
        generations=2,
        checkpoint_every=1,
    )
    train = gfs.make_scenarios(cfg, CableParams(n_robots=3), "train")
    assert [s.params.n_robots for s in train] == [3, 4] and gfs.size(train) == 4
    seed = gfs.broadcast_seed(cfg, CableParams(n_robots=3))[None]
    both, alone = gfs.scores(cfg, seed, train)[0], gfs.scores(cfg, seed, train[:1])[0]
    assert both[2] <= 4 and both[1] != alone[1]
    _, _, meta = gfs.train(cfg, tmp_path / "c.npz", progress=False)
    gfs.train(cfg, tmp_path / "c.npz", resume=True, progress=False)  # tuples survive the JSON record
    assert meta["train_scenarios"] == 4 and meta["learning_curve"]["sizes"] == {"train": 4, "validation": 4}
    for bad in ({"shared": False}, {"more_robots": (3,)}, {"more_robots": (2,)}):
        with pytest.raises(CableMJError, match="more_robots"):
            dataclasses.replace(cfg, **bad)
    # the sweep's curve is a share of every team size's validation episodes, never above 1
    run = TRAINER.train(cfg, CableParams(n_robots=3), checkpoint=None, resume=False, progress=False, command=None)
    run.write(tmp_path / "shared.json")
    counts = json.loads((tmp_path / "shared.json").read_text())["metadata"]["learning_curve"]["validation_successes"]
    assert [p["success"] for p in run.curve] == [ok / 4 for ok in counts]
