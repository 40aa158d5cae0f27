"""The method registry: every method declared once, found by name; the baseline, and learned
methods loaded from their shipped files with one-line errors."""

import dataclasses

import pytest

from cable_mj import methods
from cable_mj.envs.policy import baseline_policy
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams


def _use_registry(monkeypatch, registry: dict) -> None:
    monkeypatch.setattr(methods, "registry", lambda: registry)


@pytest.fixture
def fake_fuzzy(monkeypatch, tmp_path):
    """GFS loaders that return the baseline, and an empty shipped dir."""
    fake = {
        name: dataclasses.replace(methods.get(name), policy=lambda params, task, path: baseline_policy(params))
        for name in ("gfs", "gfs-shared")
    }
    _use_registry(monkeypatch, {**methods.registry(), **fake})
    monkeypatch.setattr(methods, "shipped_path", lambda name: tmp_path / name)
    return tmp_path


def test_baseline():
    params = CableParams(n_robots=4)
    policy = methods.load_policy("baseline", params)
    assert policy.n_robots == 4 and policy.frame == "world"


def test_baseline_takes_no_file(tmp_path):
    with pytest.raises(CableMJError, match="takes no controller file"):
        methods.load_policy("baseline", CableParams(), tmp_path / "x.json")


def test_unknown_method():
    with pytest.raises(CableMJError, match="unknown method 'sac'"):
        methods.load_policy("sac", CableParams())


def test_missing_shipped_file_says_how_to_train(fake_fuzzy):
    with pytest.raises(CableMJError) as err:
        methods.load_policy("gfs", CableParams(n_robots=5))
    assert str(err.value) == (
        "method 'gfs' has no shipped controller for 5 robots (controllers/gfs5.json, gfs5-reach-random.json "
        "missing); "
        "train one with `cable-mj train gfs --robots 5`"
    )


def test_shared_gfs_serves_any_team(fake_fuzzy):
    (fake_fuzzy / "gfs-shared.json").write_text("{}")
    for n in (3, 7):
        assert methods.load_policy("gfs-shared", CableParams(n_robots=n)).n_robots == n


def test_explicit_file_must_exist(fake_fuzzy):
    with pytest.raises(CableMJError, match="controller file not found"):
        methods.load_policy("gfs", CableParams(), fake_fuzzy / "nope.json")


def test_team_size_mismatch(fake_fuzzy, monkeypatch):
    wrong = dataclasses.replace(methods.get("gfs"), policy=lambda params, task, path: baseline_policy(CableParams()))
    _use_registry(monkeypatch, {**methods.registry(), "gfs": wrong})
    (fake_fuzzy / "gfs5.json").write_text("{}")
    with pytest.raises(CableMJError, match="policy for 3 robots, not 5"):
        methods.load_policy("gfs", CableParams(n_robots=5))


def test_greedy_tables_load_beside_the_shipped_networks():
    params = CableParams(n_robots=5)
    table, network = methods.load_policy("qlearn-table", params), methods.load_policy("qlearn", params)
    assert table.n_robots == network.n_robots == 5 and table.frame == network.frame
    assert table.name.endswith("table")


def test_every_built_in_method_is_declared_once_with_its_kind():
    registry = methods.registry()
    assert list(registry)[:2] == ["baseline", "knowledge-seed"] and list(registry)[-1] == "oracle"
    assert set(registry) == {
        "baseline",
        "knowledge-seed",
        "gfs",
        "gfs-shared",
        "qlearn",
        "qlearn-table",
        "ppo",
        "ppo-shared",
        "ppo-memory",
        "student",
        "bound",
        "bound-adaptive",
        "oracle",
    }
    assert methods.names(kind=methods.CENTRALISED) == ("oracle",)
    assert methods.names(reference=True) == ("bound", "bound-adaptive") and list(registry)[-3] == "bound"
    assert {m.name for m in registry.values() if m.trainer} == {
        "gfs",
        "gfs-shared",
        "qlearn",
        "ppo",
        "ppo-shared",
        "ppo-memory",
        "student",
    }
    assert all(m.plugin is None and m.label and m.summary for m in registry.values())


def test_the_registry_is_the_one_source_of_every_list(monkeypatch):
    """A method added to the registry is a choice of evaluate, a ladder row, a study label and, if it
    trains, a sweep method: no list elsewhere names the methods."""
    from cable_mj.cli import build_parser
    from cable_mj.reports import ladder, study, sweep

    extra = methods.Method(
        "hold",
        lambda params, task, path: baseline_policy(params),
        label="hold (test)",
        trainer="cable_mj.methods.gfs.config:TRAINER",
    )
    _use_registry(monkeypatch, {**methods.registry(), "hold": extra})
    assert "hold" in ladder.default_rows() and study.label("hold") == "hold (test)"
    assert "hold" in sweep.sweep_methods()
    args = build_parser("evaluate").parse_args(["evaluate", "--method", "hold", "--robots", "3"])
    assert args.method == "hold"


def test_a_method_needs_a_word_for_a_name_and_a_known_kind():
    with pytest.raises(CableMJError, match="non-empty word"):
        methods.Method("a@b", lambda params, task, path: None)
    with pytest.raises(CableMJError, match="kind must be one of"):
        methods.Method("x", lambda params, task, path: None, kind="telepathic")


def test_cable_mj_methods_lists_kind_training_and_shipped_files(capsys):
    from cable_mj.cli import main

    assert main(["methods"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert "centralised" in lines["oracle"] and "cable-mj train gfs" in lines["gfs-shared"]
    assert "reach: N=3,5" in lines["gfs"] and "reach-random: any N" in lines["gfs-shared"]
