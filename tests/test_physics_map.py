"""Where in reach-random each method fails: the map of mass x motor speed (reports/physics_map.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_mj.cli import main
from cable_mj.reports import physics_map


def test_the_axes_span_the_task_ranges_log_spaced():
    axes = physics_map.axes(3)
    np.testing.assert_allclose(axes["mass"], [0.01, np.sqrt(0.01 * 0.5), 0.5], rtol=1e-12)
    np.testing.assert_allclose(axes["noload_speed"], [0.1, 0.5, 2.5], rtol=1e-12)


def test_the_oracle_holds_every_corner_where_the_hand_rule_breaks_down():
    maps = physics_map.physics_map(("baseline", "oracle"), teams=(3,), points=2, count=3)
    cells = {m["method"]: np.array(m["successes"]) for m in maps}
    assert (cells["oracle"] == 3).all()
    assert cells["baseline"][1, 0] == 0  # 0.5 kg on the paper's motors: the hand rule pumps it up (reach-heavy)
    summary = {s["method"]: s for s in physics_map.summary(maps)}
    assert summary["oracle"]["held"] == 4 and summary["oracle"]["arrival_vs_oracle"] == 1.0
    assert summary["baseline"]["held"] < 4 and summary["baseline"]["lost"] >= 1


def test_the_bound_is_not_mapped():
    rows = physics_map.default_rows()
    assert "bound" not in rows and "bound-adaptive" in rows and "oracle" in rows


def test_the_command_writes_the_table_the_data_and_a_figure(tmp_path, capsys):
    out = tmp_path / "map"
    argv = [
        "physics-map",
        "--out",
        str(out),
        "--robots",
        "3",
        "--points",
        "2",
        "--targets",
        "1",
        "--methods",
        "baseline",
    ]
    assert main(argv) == 0
    data = json.loads((out / "physics_map.json").read_text())
    assert data["command"].startswith("cable-mj physics-map") and data["rows"][0]["method"] == "baseline"
    assert "| baseline | 3 |" in (out / "physics_map.md").read_text()
    assert (out / "fig_physics_map_n3.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--points", "1"], "--points"),
        (["--targets", "0"], "--targets"),
        (["--methods", "telepathy"], "unknown ladder row"),
    ],
)
def test_bad_arguments_are_one_line_errors(tmp_path, capsys, argv, message):
    assert main(["physics-map", "--out", str(tmp_path), *argv]) == 2
    assert message in capsys.readouterr().err
