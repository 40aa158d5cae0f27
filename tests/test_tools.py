"""The models in every MuJoCo tool: plain MuJoCo, MJX, MuJoCo Warp, composition into a user's
``MjSpec`` scene, and ``dm_control.mjcf``. Each tool steps the same 1 s of random voltages from
``home`` and is compared with C MuJoCo. MJX and Warp are optional (``pip install
cable_mj[mjx]``, ``cable_mj[warp]``): their tests skip where they are not installed; CI installs
them, so there they run."""

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cable_mj.physics.compose import attach_team, mjcf_team, reset_team
from cable_mj.physics.model import build_model
from cable_mj.physics.params import CableParams

MODELS = Path(__file__).resolve().parents[1] / "models"
PARAMS = CableParams(n_robots=3)


def voltage_schedule(params: CableParams, seed: int = 0, holds: int = 5, steps_per_hold: int = 200) -> np.ndarray:
    """One row of voltages per physics step: ``holds`` random levels, 1 s in all by default."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(-params.max_voltage, params.max_voltage, size=(holds, params.n_robots))
    return np.repeat(levels, steps_per_hold, axis=0)


def c_trajectory(model: mujoco.MjModel, schedule: np.ndarray) -> np.ndarray:
    """qpos after each step of C MuJoCo from ``home``, shape (steps, nq)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    out = []
    for volts in schedule:
        data.ctrl[:] = volts
        mujoco.mj_step(model, data)
        out.append(data.qpos.copy())
    return np.array(out)


def committed(name: str = "cable3.xml") -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MODELS / name))


def test_schedule_moves_the_object():
    """The comparisons below mean something: the object and the reels travel centimetres."""
    q = c_trajectory(build_model(PARAMS), voltage_schedule(PARAMS))
    assert np.abs(q[:, :2]).max() > 0.01 and np.abs(q[:, 2:] - q[0, 2:]).max() > 0.02


@pytest.mark.parametrize("name", ["cable3.xml", "cable5.xml"])
def test_plain_mujoco_steps_the_committed_file_like_the_generator(name):
    params = CableParams(n_robots=int(name[5]))
    schedule = voltage_schedule(params)
    from_file, exact = c_trajectory(committed(name), schedule), c_trajectory(build_model(params), schedule)
    assert np.all(np.isfinite(from_file))
    assert np.max(np.abs(from_file - exact)) <= 1e-6  # the file's 6 significant digits (measured 1e-8)


def test_mjx_trajectory_equals_c_mujoco():
    jax = pytest.importorskip("jax")
    mjx = pytest.importorskip("mujoco.mjx")
    model = committed()
    schedule = voltage_schedule(PARAMS)
    reference = c_trajectory(model, schedule)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    x64 = jax.config.read("jax_enable_x64")
    jax.config.update("jax_enable_x64", True)  # float32 drifts to ~2e-6 m in 1 s
    try:
        mx, dx = mjx.put_model(model), mjx.put_data(model, data)

        @jax.jit
        def rollout(dx, schedule):
            def step(dx, volts):
                new = mjx.step(mx, dx.replace(ctrl=volts))
                return jax.tree.map(lambda a, b: a.astype(b.dtype), new, dx), new.qpos  # keep scan's carry types

            return jax.lax.scan(step, dx, schedule)[1]

        qpos = np.asarray(rollout(dx, jax.numpy.asarray(schedule)))
    finally:
        jax.config.update("jax_enable_x64", x64)
    assert qpos.dtype == np.float64
    assert np.max(np.abs(qpos - reference)) <= 1e-6


def test_warp_on_cpu_steps_like_c_mujoco():
    wp = pytest.importorskip("warp")
    mjw = pytest.importorskip("mujoco_warp")
    wp.config.quiet = True
    model = committed()
    schedule = voltage_schedule(PARAMS)
    reference = c_trajectory(model, schedule)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    with wp.ScopedDevice("cpu"):
        mw, dw = mjw.put_model(model), mjw.put_data(model, data)
        qpos = []
        for volts in schedule:
            dw.ctrl.assign(volts[None].astype(np.float32))
            mjw.step(mw, dw)
            qpos.append(dw.qpos.numpy()[0].copy())
    assert np.max(np.abs(np.array(qpos) - reference)) <= 1e-5  # float32


def _user_scene() -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """A scene with MuJoCo's defaults (Euler, 2 ms, gravity) and a ball of its own."""
    scene = mujoco.MjSpec()
    scene.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    ball = scene.worldbody.add_body(name="ball", pos=[0, 0, 1])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    return scene, ball


def test_two_teams_in_a_user_scene_agree_with_one_team_alone(capfd):
    scene, _ = _user_scene()
    teams = {"left/": (-1.5, 0, 0), "right/": (1.5, 0, 0)}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the helper leaves attach nothing to warn about
        for prefix, pos in teams.items():
            attach_team(scene, PARAMS, prefix, pos)
        model = scene.compile()
    assert "conflict" not in capfd.readouterr().err  # MuJoCo 4 prints the warning instead
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST and model.opt.timestep == PARAMS.timestep
    np.testing.assert_array_equal(model.opt.gravity, [0, 0, -9.81])  # the scene keeps its gravity
    data = mujoco.MjData(model)
    for prefix in teams:
        reset_team(model, data, prefix, PARAMS)
    schedules = {p: voltage_schedule(PARAMS, seed=k) for k, p in enumerate(teams)}
    joints = ["object_x", "object_y"] + [f"reel{i}" for i in range(PARAMS.n_robots)]
    qadr = {p: [model.joint(p + j).qposadr[0] for j in joints] for p in teams}
    motors = {p: [model.actuator(f"{p}motor{i}").id for i in range(PARAMS.n_robots)] for p in teams}
    composed = {p: [] for p in teams}
    for step in range(len(schedules["left/"])):
        for p in teams:
            data.ctrl[motors[p]] = schedules[p][step]
        mujoco.mj_step(model, data)
        for p in teams:
            composed[p].append(data.qpos[qadr[p]].copy())
    alone = build_model(PARAMS)
    for p in teams:
        assert np.all(np.isfinite(composed[p]))
        assert np.max(np.abs(np.array(composed[p]) - c_trajectory(alone, schedules[p]))) <= 1e-12
    assert data.body("ball").xpos[2] < 0.9  # the scene's own body still falls


def test_plain_attach_without_the_helper_diverges(tmp_path, monkeypatch):
    """Why the helper exists: attach keeps the scene's Euler step and the team blows up (MuJoCo
    flags the bad acceleration and resets the state) within 10 ms."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    scene, _ = _user_scene()
    frame = scene.worldbody.add_frame()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # attach's own option-conflict warning
        scene.attach(mujoco.MjSpec.from_file(str(MODELS / "cable3.xml")), prefix="team/", frame=frame)
        model = scene.compile()
    data = mujoco.MjData(model)
    reset_team(model, data, "team/", PARAMS)
    data.ctrl[model.actuator("team/motor0").id] = PARAMS.max_voltage
    for _ in range(5):
        mujoco.mj_step(model, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0


def test_dm_control_mjcf_attach_works():
    mjcf = pytest.importorskip("dm_control.mjcf")
    arena = mjcf.RootElement()
    arena.worldbody.add("geom", type="plane", size=[3, 3, 0.1])
    mjcf_team(arena, PARAMS, "left", (-1.5, 0, 0))
    mjcf_team(arena, PARAMS, "right", (1.5, 0, 0))
    physics = mjcf.Physics.from_mjcf_model(arena)
    model, data = physics.model.ptr, physics.data.ptr
    for name in ("left", "right"):
        reset_team(model, data, f"{name}/", PARAMS, target_body=f"{name}_target")
    physics.named.data.mocap_pos["right_target"][:2] += [0.1, 0.05]  # the targets move as in the suite
    schedule = voltage_schedule(PARAMS)
    motors = [model.actuator(f"left/motor{i}").id for i in range(PARAMS.n_robots)]
    qadr = [model.joint(f"left/{j}").qposadr[0] for j in ["object_x", "object_y", "reel0", "reel1", "reel2"]]
    composed = []
    for volts in schedule:
        data.ctrl[motors] = volts
        physics.step()
        composed.append(data.qpos[qadr].copy())
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.max(np.abs(np.array(composed) - c_trajectory(committed(), schedule))) <= 1e-12
