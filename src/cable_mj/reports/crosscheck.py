"""MuJoCo, the analytic twin and the paper's Eqn 1 measured against each other, and the model's
two actuator forms (affine ``<general>`` and native ``dcmotor``) against each other.

The tests assert bounds on these figures; ``cable-mj crosscheck`` prints them, so the numbers
in the README and the notes come from a command anyone can rerun.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cable_mj.envs.target_sets import sample_targets
from cable_mj.physics.model import build_model, dcmotor_supported
from cable_mj.physics.params import CableParams
from cable_mj.physics.twin import Twin, TwinState

#: The layouts the cross-check covers: both shipped teams and one irregular team.
LAYOUTS = {
    "n3": CableParams(n_robots=3),
    "n5": CableParams(n_robots=5),
    "irregular4": CableParams(robot_positions=((0.05, 0.55), (-0.5, 0.1), (-0.2, -0.45), (0.45, -0.3))),
}


def set_state(data: mujoco.MjData, state: TwinState, b: int, volts: np.ndarray) -> None:
    """Copy batch row ``b`` of a twin state and its voltages into MuJoCo's data."""
    data.qpos[:2], data.qpos[2:] = state.obj_pos[b], state.reel_pos[b]
    data.qvel[:2], data.qvel[2:] = state.obj_vel[b], state.reel_vel[b]
    data.ctrl[:] = volts


def random_states(params: CableParams, count: int, rng: np.random.Generator) -> TwinState:
    """Object anywhere in the workspace, spools anywhere in their travel (a few past the stops),
    so that some cables are slack and some reels sit on a stop."""
    n = params.n_robots
    obj = sample_targets(params, count, seed=int(rng.integers(1 << 30)))
    reel = rng.uniform(params.reel_min - 0.01, 1.6, size=(count, n))
    return TwinState(
        obj_pos=obj,
        obj_vel=rng.normal(scale=0.3, size=(count, 2)),
        reel_pos=reel,
        reel_vel=rng.normal(scale=0.1, size=(count, n)),
        broken=np.zeros(count, bool),
    )


def acceleration_errors(params: CableParams, count: int = 1000, seed: int = 0) -> dict:
    """Worst relative acceleration error, twin vs MuJoCo over ``count`` random states, and the
    object's vs the paper's literal ``k sum (p_i - l0) u_i - k N r_B`` where every cable is taut
    (regular layouts only: the literal form needs sum r_i = 0)."""
    model, twin = build_model(params), Twin(params)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    state = random_states(params, count, rng)
    volts = rng.uniform(-params.max_voltage, params.max_voltage, size=(count, params.n_robots))
    obj_acc, reel_acc = twin.accelerations(state, volts)
    lengths = twin.cable_lengths(state)
    out: dict = {"states": count, "slack": 0, "taut": 0, "twin_vs_mujoco": 0.0, "eqn1_vs_mujoco": None}
    k, n = params.stiffness, params.n_robots
    for b in range(count):
        set_state(data, state, b, volts[b])
        mujoco.mj_forward(model, data)
        ours = np.concatenate([obj_acc[b], reel_acc[b]])
        scale = np.maximum(np.abs(data.qacc), 1.0)
        out["twin_vs_mujoco"] = max(out["twin_vs_mujoco"], float(np.max(np.abs(ours - data.qacc) / scale)))
        out["slack"] += int(np.any(lengths[b] < params.rest_length))
        if params.is_regular and np.all(lengths[b] > params.rest_length):
            out["taut"] += 1
            u = params.robots - state.obj_pos[b]
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            literal = k * ((state.reel_pos[b] - params.rest_length)[:, None] * u).sum(0) - k * n * state.obj_pos[b]
            err = float(np.max(np.abs(literal / params.mass - data.qacc[:2]) / scale[:2]))
            out["eqn1_vs_mujoco"] = max(out["eqn1_vs_mujoco"] or 0.0, err)
    return out


def run_both(params: CableParams, volt_schedule: np.ndarray, state0: TwinState | None = None) -> tuple:
    """Step MuJoCo and the twin side by side from ``state0`` (default ``home``) under one voltage
    row per physics step. Returns (worst position error, MuJoCo break step, twin break step)."""
    model, twin = build_model(params), Twin(params)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    state = twin.home(1) if state0 is None else state0
    set_state(data, state, 0, volt_schedule[0])
    err, break_mj, break_twin = 0.0, None, None
    for step, volts in enumerate(volt_schedule):
        data.ctrl[:] = volts
        mujoco.mj_step(model, data)
        twin.step(state, volts[None])
        err = max(
            err,
            float(np.max(np.abs(data.qpos[:2] - state.obj_pos[0]))),
            float(np.max(np.abs(data.qpos[2:] - state.reel_pos[0]))),
        )
        mujoco.mj_fwdPosition(model, data)  # mj_step leaves ten_length at the pre-step state
        if break_mj is None and np.any(data.ten_length > params.break_length):
            break_mj = step
        if break_twin is None and state.broken[0]:
            break_twin = step
        if break_mj is not None and break_twin is not None:
            break
    return err, break_mj, break_twin


def trajectory_error(params: CableParams, sequences: int = 20, seed: int = 1) -> float:
    """Worst position error over ``sequences`` random piecewise-constant 2 s voltage schedules
    (ten 200 ms holds each) from ``home``."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(sequences):
        holds = rng.uniform(-params.max_voltage, params.max_voltage, size=(10, params.n_robots))
        worst = max(worst, run_both(params, np.repeat(holds, 200, axis=0))[0])
    return worst


def actuator_forms_difference(params: CableParams, sequences: int = 5, seed: int = 2) -> float | None:
    """Worst |qpos| or |qvel| difference between the affine and the dcmotor model stepped side by
    side under random 2 s voltage schedules from ``home`` (0.0: bit-identical). None where this
    MuJoCo has no dcmotor (before 3.7)."""
    if not dcmotor_supported():
        return None
    models = [build_model(params, form) for form in ("affine", "dcmotor")]
    datas = [mujoco.MjData(m) for m in models]
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(sequences):
        for m, d in zip(models, datas):
            mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        for volts in rng.uniform(-params.max_voltage, params.max_voltage, size=(10, params.n_robots)):
            for _ in range(200):
                for m, d in zip(models, datas):
                    d.ctrl[:] = volts
                    mujoco.mj_step(m, d)
                a, b = datas
                worst = max(worst, float(np.max(np.abs(a.qpos - b.qpos))), float(np.max(np.abs(a.qvel - b.qvel))))
    return worst


def report() -> list[dict]:
    """Every figure for every layout (what ``cable-mj crosscheck`` prints)."""
    rows = []
    for name, params in LAYOUTS.items():
        row = {"layout": name, **acceleration_errors(params)}
        row["trajectory_m"] = trajectory_error(params) if params.is_regular else None
        row["affine_vs_dcmotor"] = actuator_forms_difference(params)
        rows.append(row)
    return rows
