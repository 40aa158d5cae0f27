"""The cable system as a BenchMARL task, so BenchMARL's algorithms (MAPPO, IPPO, MASAC, ...) and
experiment runner train on the batched twin (:class:`cable_mj.integrations.torchrl.CableTorchRLEnv`,
one agent per robot, the centralised ``state`` for critics that take one)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from cable_mj.integrations.benchmarl import CableTask

    task = CableTask.REACH3.get_task()                 # or get_task({"task": "reach-random", "stiffness": 80.0})
    config = ExperimentConfig.get_from_yaml()
    config.loggers = ["csv"]                           # BenchMARL's default adds wandb
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=config).run()

A task's config is :class:`CableTorchRLEnv`'s keywords (``n_robots``, ``task``, ``frame``,
``reward_scale``, any CableParams field). Continuous actions only: the voltages. BenchMARL logs
the ended episodes' success, arrival and cost (``log_info``). Needs ``pip install 'cable_mj[benchmarl]'``.
"""

from __future__ import annotations

from collections.abc import Callable

from benchmarl.environments.common import Task, TaskClass
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

from cable_mj.envs.gymnasium import unit_reward_scale
from cable_mj.integrations.torchrl import CableTorchRLEnv
from cable_mj.physics.params import CableParams

#: Each task's team; its other defaults: robot-frame inputs, rewards of order 1 (the paper's motors).
TEAM_SIZES = {"REACH3": 3, "REACH5": 5}


class CableTaskClass(TaskClass):
    """One configured cable task (BenchMARL's ``TaskClass``)."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        config = dict(self.config)

        def make() -> EnvBase:
            env = CableTorchRLEnv(num_envs, device=device, **config)
            if seed is not None:
                env.set_seed(seed)
            return env

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return env.envs.params.n_control_steps

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {"agents": env.agent_names}

    def observation_spec(self, env: EnvBase) -> Composite:
        return Composite({"agents": env.full_observation_spec_unbatched["agents"].clone()})

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def log_info(batch: TensorDictBase) -> dict[str, float]:
        """The ended episodes' mean success, arrival and cost in the collected batch."""
        done = batch.get(("next", "done")).squeeze(-1)
        if not done.any():
            return {}
        episode = batch.get(("next", "episode"))
        return {
            f"cable/{key}": episode.get(key).squeeze(-1)[done].float().mean().item()
            for key in ("success", "arrived", "cost")
        }

    @staticmethod
    def env_name() -> str:
        return "cable_mj"


class CableTask(Task):
    """The cable tasks for BenchMARL (the paper's reach task, teams of 3 and 5)."""

    REACH3 = None
    REACH5 = None

    @staticmethod
    def associated_class():
        return CableTaskClass

    def get_task(self, config: dict | None = None) -> TaskClass:
        """This task with ``config`` over its defaults (no YAML file: the defaults live here)."""
        defaults = {
            "n_robots": TEAM_SIZES[self.name],
            "frame": "robot",
            "reward_scale": unit_reward_scale(CableParams()),
        }
        return self.associated_class()(name=self.name, config={**defaults, **(config or {})})
