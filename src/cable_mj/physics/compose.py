"""Put cable teams into a scene of your own, with ``MjSpec`` or with ``dm_control.mjcf``.

A team model needs three things from whatever scene holds it, and attaching does not carry them
over (``MjSpec.attach`` keeps the parent's options with only a warning; ``dm_control.mjcf``
drops the child's ``<option>`` silently):

- an implicit integrator: the motors' back-EMF damps each reel on a 17 µs time constant, and
  Euler or RK4 diverge within a few 1 ms steps. A scene on Euler or RK4 is switched to
  ``implicitfast``; ``implicit`` and ``implicitfast`` are kept.
- a step of at most ``params.timestep``: a longer scene step is shortened to it.
- no gravity on the team: the reels slide vertically (the picture of the winding) and must not
  feel weight. The team's bodies get ``gravcomp=1``, so the scene keeps its own gravity for
  everything else.

Both routes return with these set, and each team under its own name prefix, side by side with
other teams or anything else in the scene. :func:`reset_team` puts a team at its ``home`` state.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.physics.model import build_spec, to_xml
from cable_mj.physics.params import CableParams

IMPLICIT = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
_MJCF_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
#: MuJoCo's default step, for a dm_control scene that does not set one.
DEFAULT_TIMESTEP = 0.002


def scene_options(integrator: int, timestep: float, params: CableParams) -> tuple[int, float]:
    """The (integrator, timestep) a scene needs to hold a team: the implicit integrators kept,
    anything else made ``implicitfast``; the step at most ``params.timestep``."""
    integrator = integrator if integrator in IMPLICIT else mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return integrator, min(timestep, params.timestep)


def attach_team(
    scene: mujoco.MjSpec, params: CableParams | None = None, prefix: str = "team/", pos=(0.0, 0.0, 0.0)
) -> mujoco.MjsFrame:
    """Attach a team (``build_spec(params)``) into ``scene`` at ``pos``, names prefixed by
    ``prefix``, after setting the scene's integrator and step (:func:`scene_options`); returns
    the frame it hangs from. The team's table, robots, cameras and light come along."""
    params = params or CableParams()
    option = scene.option
    option.integrator, option.timestep = scene_options(option.integrator, option.timestep, params)
    team = build_spec(params)
    for body in team.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    # agree with the scene on every option first, so that attaching has no conflict to warn about
    team.option.integrator, team.option.timestep = option.integrator, option.timestep
    team.option.gravity = option.gravity
    frame = scene.worldbody.add_frame(pos=list(pos))
    scene.attach(team, prefix=prefix, frame=frame)
    return frame


def mjcf_team(arena, params: CableParams | None = None, name: str | None = None, pos=(0.0, 0.0, 0.0)):
    """Attach a team into a ``dm_control.mjcf`` ``arena`` at ``pos``; returns the attachment frame.

    ``mjcf`` attaches under a new body, and MuJoCo wants a mocap body directly under the world, so
    the team's mocap ``target`` is moved into the arena's worldbody as ``{name}_target`` (name
    defaults to ``cable{N}``); the rest lives under ``{name}/``. The arena's integrator and step
    are set as :func:`scene_options` says, the team's bodies get ``gravcomp``."""
    from dm_control import mjcf

    params = params or CableParams()
    team = mjcf.from_xml_string(to_xml(params))
    if name is not None:
        team.model = name
    target = team.find("body", "target")
    target_xml = target.to_xml_string()
    target.remove()
    for body in team.worldbody.find_all("body"):
        body.gravcomp = 1.0
    integrator = _MJCF_INTEGRATORS.get(arena.option.integrator or "Euler")
    if integrator is None:
        raise CableMJError(f"unknown integrator {arena.option.integrator!r} in the arena")
    integrator, timestep = scene_options(integrator, arena.option.timestep or DEFAULT_TIMESTEP, params)
    arena.option.integrator = {v: k for k, v in _MJCF_INTEGRATORS.items()}[integrator]
    arena.option.timestep = timestep
    frame = arena.attach(team)
    frame.pos = list(pos)
    moved = mjcf.from_xml_string(f"<mujoco><worldbody>{target_xml}</worldbody></mujoco>").find("body", "target")
    new = arena.worldbody.add(
        "body", name=f"{team.model}_target", mocap=True, pos=np.asarray(moved.pos) + np.asarray(pos)
    )
    for geom in moved.find_all("geom"):
        new.add("geom", **{**geom.get_attributes(), "name": f"{team.model}_{geom.name}"})
    return frame


def reset_team(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    prefix: str,
    params: CableParams | None = None,
    target_body: str | None = None,
) -> None:
    """Put the team named ``prefix...`` at ``home``: cables 1.5 m, at rest, motors at the hold
    voltage; its mocap target (default ``{prefix}target``) at the start point."""
    params = params or CableParams()
    home = params.home_object_position
    joints = [("object_x", home[0]), ("object_y", home[1])] + [
        (f"reel{i}", p) for i, p in enumerate(params.home_reel_lengths)
    ]
    for joint, value in joints:
        j = model.joint(prefix + joint)
        data.qpos[j.qposadr[0]], data.qvel[j.dofadr[0]] = value, 0.0
    for i in range(params.n_robots):
        data.ctrl[model.actuator(f"{prefix}motor{i}").id] = params.hold_voltage
    body = model.body(target_body or f"{prefix}target")
    data.mocap_pos[body.mocapid[0]] = model.body_pos[body.id]
