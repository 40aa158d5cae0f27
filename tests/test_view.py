"""``cable-mj view`` opens the viewer at ``home`` where there is a display, and says in one line
why it cannot where there is none."""

import numpy as np

from cable_mj import cli
from cable_mj.commands import view
from cable_mj.physics.params import CableParams


def test_no_display_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(view.sys, "platform", "linux")
    assert cli.main(["view", "--robots", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no display" in err


def test_an_unreachable_display_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":99")  # nothing listens there
    monkeypatch.setattr(view.sys, "platform", "linux")
    assert cli.main(["view", "--robots", "3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot open a window on :99" in err and "cable-mj render" in err


def test_viewer_opens_at_the_home_keyframe(monkeypatch):
    import mujoco.viewer

    opened = []
    monkeypatch.setattr(view, "has_display", lambda: True)
    monkeypatch.setattr(view, "check_window_system", lambda: None)
    monkeypatch.setattr(mujoco.viewer, "launch", lambda model, data: opened.append((model, data)))
    assert cli.main(["view", "--robots", "4"]) == 0
    ((model, data),) = opened
    params = CableParams(n_robots=4)
    assert model.nu == 4
    np.testing.assert_allclose(data.ctrl, params.hold_voltage)
    np.testing.assert_allclose(data.ten_length, params.initial_cable_length, atol=1e-12)
    assert np.max(np.abs(data.qacc)) < 1e-9  # at rest: the hold voltage balances the cables
    mujoco.mj_step(model, data)
    assert np.max(np.abs(data.qvel)) < 1e-9
