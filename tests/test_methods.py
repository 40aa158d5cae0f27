"""The method registry: the baseline, and learned methods loaded from their shipped files with
one-line errors."""

import dataclasses

import pytest

from cable_mj import methods
from cable_mj.envs.policy import baseline_policy
from cable_mj.errors import CableMJError
from cable_mj.physics.params import CableParams


@pytest.fixture
def fake_fuzzy(monkeypatch, tmp_path):
    """GFS loaders that return the baseline, and an empty shipped dir."""
    fake = {name: dataclasses.replace(methods.LEARNED[name], loader=lambda path, params: baseline_policy(params))
            for name in ("gfs", "gfs-shared")}
    monkeypatch.setattr(methods, "LEARNED", {**methods.LEARNED, **fake})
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
    assert str(err.value) == ("method 'gfs' has no shipped controller for 5 robots (controllers/gfs5.json missing); "
                              "train one with `cable-mj train gfs --robots 5`")


def test_shared_gfs_serves_any_team(fake_fuzzy):
    (fake_fuzzy / "gfs-shared.json").write_text("{}")
    for n in (3, 7):
        assert methods.load_policy("gfs-shared", CableParams(n_robots=n)).n_robots == n


def test_explicit_file_must_exist(fake_fuzzy):
    with pytest.raises(CableMJError, match="controller file not found"):
        methods.load_policy("gfs", CableParams(), fake_fuzzy / "nope.json")


def test_team_size_mismatch(fake_fuzzy, monkeypatch):
    wrong = dataclasses.replace(methods.LEARNED["gfs"], loader=lambda path, params: baseline_policy(CableParams()))
    monkeypatch.setitem(methods.LEARNED, "gfs", wrong)
    (fake_fuzzy / "gfs5.json").write_text("{}")
    with pytest.raises(CableMJError, match="policy for 3 robots, not 5"):
        methods.load_policy("gfs", CableParams(n_robots=5))


def test_greedy_tables_load_beside_the_shipped_networks():
    params = CableParams(n_robots=5)
    table, network = methods.load_policy("qlearn-table", params), methods.load_policy("qlearn", params)
    assert table.n_robots == network.n_robots == 5 and table.frame == network.frame
    assert table.name.endswith("table")
