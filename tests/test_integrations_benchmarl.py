"""BenchMARL on the twin: its own experiment runner trains MAPPO (centralised critic on the
state, shared decentralised actors) and IPPO on the cable task for one short iteration and
logs our episode scores. Skipped without the benchmarl extra."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("benchmarl")

from benchmarl.algorithms import IppoConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

from cable_mj.integrations.benchmarl import CableTask  # noqa: E402

SHORT = {"episode_s": 0.2, "hold_s": 0.1}  # 10 control steps


def tiny_experiment_config(folder) -> ExperimentConfig:
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = 80
    config.on_policy_collected_frames_per_batch = 40
    config.on_policy_n_envs_per_worker = 4
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 20
    config.evaluation = True
    config.evaluation_interval = 40
    config.evaluation_episodes = 2
    config.render = False
    config.loggers = ["csv"]
    config.create_json = True
    config.save_folder = str(folder)
    return config


@pytest.mark.parametrize("algorithm, name", [(MappoConfig, "mappo"), (IppoConfig, "ippo")])
def test_benchmarl_experiment_runs_on_the_cable_task(algorithm, name, tmp_path):
    task = CableTask.REACH3.get_task(SHORT)
    experiment = Experiment(
        task=task,
        algorithm_config=algorithm.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=tiny_experiment_config(tmp_path),
    )
    experiment.run()
    assert experiment.total_frames == 80
    (report,) = tmp_path.glob("*/*.json")  # BenchMARL's own results file, what its plotting reads
    run = json.loads(report.read_text())["cable_mj"]["reach3"][name]["seed_0"]
    assert run["step_2"]["step_count"] == 80 and len(run["absolute_metrics"]["return"]) == 1
    assert len(list(tmp_path.glob("*/*/scalars/cable_success.csv"))) == 1  # our scores, through log_info
