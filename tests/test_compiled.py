"""The compiled closed loop (cable_mj.envs.compiled) runs the episodes the Python loop runs, keeps
each robot's voltage a function of its own inputs, and steps aside where it cannot serve."""

import numpy as np
import pytest

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.compiled import chunk_size, kernel_of
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
from cable_mj.envs.tasks import TASKS, episode_draw, standard_targets
from cable_mj.methods import load_policy
from cable_mj.physics.kernels import CHUNK
from cable_mj.physics.params import CableParams

FIELDS = ("cost", "arrival_time", "settling_time", "sse", "t_end", "energy_j", "mean_abs_dv", "ripple_v")


def _episodes(method, task, count, seconds, **kwargs):
    """The Python loop's and the compiled loop's episodes of ``method`` on ``task``'s first test
    episodes (its physics, delays and sensor noise), ``seconds`` long."""
    spec = TASKS[task]
    params = spec.params(5).with_episode(seconds)
    targets = standard_targets(spec, params, "test", count)
    draw = episode_draw(spec, params, count).episode_kwargs()
    policy = load_policy(method, params)
    return [run_episodes(params, policy, targets, compiled=c, **draw, **kwargs) for c in (False, True)]


@pytest.mark.parametrize(
    "method, task",
    [
        ("baseline", "reach-random"),  # per-episode physics, delays and sensor noise
        ("gfs", "reach-noisy"),
    ],
)
def test_the_compiled_loop_runs_the_python_loops_episodes(method, task):
    """130 episodes: two full chunks of 64 and a part, on every thread: the same episodes to the bit
    (both loops take the angle from libm's atan2)."""
    python, compiled = _episodes(method, task, 130, 3.0)
    for name in ("success", "arrived", "broken", *FIELDS):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name), err_msg=name)


def test_a_chunk_whose_episodes_all_break_stops_and_the_rest_run_on():
    """The first 70 episodes' cables break a hair past their start length, so those episodes end
    in the first periods; the loop stops those chunks early and scores every episode as Python does."""
    params = CableParams(n_robots=5).with_episode(2.0)
    fragile = params.replace(break_length=params.initial_cable_length + 1e-3)
    physics = [fragile] * 70 + [params] * 80
    targets = np.tile([[0.05, 0.02]], (150, 1))
    policy = baseline_policy(params)
    python, compiled = (run_episodes(params, policy, targets, physics=physics, compiled=c) for c in (False, True))
    assert python.broken[:70].all() and not python.broken[70:].any()
    np.testing.assert_array_equal(compiled.broken, python.broken)
    for name in FIELDS:
        np.testing.assert_allclose(getattr(compiled, name), getattr(python, name), rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("method", ["baseline", "gfs"])
def test_a_robots_compiled_voltage_reads_its_own_inputs_alone(method):
    """Scrambling every other robot's inputs leaves robot i's voltages as they were."""
    params = CableParams(n_robots=5)
    act, weights = load_policy(method, params).kernel(64)
    rng = np.random.default_rng(0)
    inputs = rng.uniform(-1, 1, (64, 5, 4))
    volts = np.empty((64, 5))
    act(weights, inputs, volts, 0, 64)
    for i in range(5):
        scrambled = rng.uniform(-1, 1, inputs.shape)
        scrambled[:, i] = inputs[:, i]
        out = np.empty((64, 5))
        act(weights, scrambled, out, 0, 64)
        np.testing.assert_array_equal(out[:, i], volts[:, i])


def test_the_compiled_voltages_are_the_policys():
    params = CableParams(n_robots=5)
    inputs = np.random.default_rng(1).uniform(-1, 1, (40, 5, 4))
    for method in ("baseline", "gfs"):
        policy = load_policy(method, params)
        act, weights = policy.kernel(40)
        volts = np.empty((40, 5))
        act(weights, inputs, volts, 0, 40)
        np.testing.assert_array_equal(volts, policy(inputs), err_msg=method)


def test_where_the_loop_cannot_serve_there_is_no_kernel():
    """The compiled loop serves the twin's paper inputs with no recorder, moving target or fault;
    elsewhere (and for a policy without a kernel) the evaluator's Python loop runs."""
    params = CableParams(n_robots=3)
    policy = baseline_policy(params)
    targets = np.zeros((4, 2))
    env = BatchEnv(params, 4)
    env.reset(targets)
    assert kernel_of(env, policy) is not None
    assert kernel_of(env, load_policy("oracle", params)) is None
    for kwargs in ({"backend": "mujoco"}, {"record": True}, {"observations": "proprio"}):
        env = BatchEnv(params, 4, **kwargs)
        env.reset(targets)
        assert kernel_of(env, policy) is None, kwargs


@pytest.mark.parametrize("batch, threads", [(456, 2), (4096, 2), (130, 2), (100, 1), (1, 4), (129, 3)])
def test_the_threads_share_the_chunks_evenly(batch, threads):
    """Each thread's equal run of chunks holds as many episodes as another's, to within one per chunk."""
    size = chunk_size(batch, threads)
    runs = -(-batch // (threads * CHUNK))  # chunks per thread
    episodes = [max(0, min(batch, (t + 1) * runs * size) - t * runs * size) for t in range(threads)]
    assert size <= CHUNK and sum(episodes) == batch
    assert max(episodes) - min(episodes) <= runs
