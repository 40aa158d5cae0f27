"""IPPO: one Gaussian policy shared by every robot, each acting on its own robot-frame inputs,
trained by PPO on the batched twin (:mod:`~cable_mj.methods.ppo.learner`, its settings
:mod:`~cable_mj.methods.ppo.config`, the deployed actor without torch :mod:`~cable_mj.methods.ppo.actor`). ``ppo`` is trained per team size; ``ppo-shared`` on
several, and serves any team; ``ppo-memory`` acts on each robot's own memory (``--memory
history``: :mod:`~cable_mj.methods.memory`), trained on reach-random for every level and any team,
with a critic that is told each episode's physics (``--critic privileged``; the actor is not)."""

from __future__ import annotations

from cable_mj.methods import Method, from_file

TRAINER = "cable_mj.methods.ppo.config:TRAINER"


POLICY = from_file("cable_mj.methods.ppo.actor:policy_from_file")  # ppo and ppo-shared: one file format


METHODS = (
    Method(
        "ppo",
        POLICY,
        label="PPO (IPPO, one net per N)",
        stem="ppo{n}",
        trainer=TRAINER,
        tracking=True,
        train_hint="cable-mj train ppo --robots {n}",
        summary="IPPO: one network shared by the robots of a team size",
    ),
    Method(
        "ppo-shared",
        POLICY,
        label="PPO shared (any N)",
        stem="ppo-shared",
        trainer=TRAINER,
        train_settings=(("robots", (3, 5, 8)), ("num_envs", 128)),
        tracking=True,
        train_hint="cable-mj train ppo --robots 3 5 8 --num-envs 128 --out controllers/ppo-shared.json",
        summary="IPPO trained on several team sizes: one network for any team",
    ),
    Method(
        "ppo-memory",
        POLICY,
        label="PPO with memory (own history, privileged critic)",
        stem="ppo-memory",
        trainer=TRAINER,
        train_settings=(
            ("robots", (3, 5)),
            ("observations", "proprio"),
            ("memory", "history"),
            ("critic", "privileged"),
        ),
        train_hint="cable-mj train ppo --robots 3 5 --task reach-random --observations proprio --memory history "
        "--critic privileged --total-env-steps 12000000 "
        "--validate-on reach reach-fast reach-heavy reach-edge reach-noisy reach-random",
        summary="PPO on each robot's own memory (its last observations and commands, a clock, its motor's fit); "
        "in training its critic is also told each episode's physics",
    ),
)
