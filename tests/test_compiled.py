"""The compiled closed loop (cable_mj.envs.compiled) runs the episodes the Python loop runs (to the
bit for the hand rule and the GFS, to the networks' precision for PPO's and Q-learning's), keeps
each robot's voltage a function of its own inputs, and steps aside where it cannot serve."""

import numba
import numpy as np
import pytest

from cable_mj.envs.batch import BatchEnv
from cable_mj.envs.compiled import chunk_size, kernel_of
from cable_mj.envs.policy import DecentralisedPolicy, NetworkForm, baseline_policy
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


@pytest.mark.parametrize(
    "method, task, rtol",
    [
        ("ppo", "reach-noisy", 1e-3),  # float32: the energy, a sum of squares over 500 periods, moves most
        ("qlearn", "reach", 1e-8),  # float64
    ],
)
def test_the_networks_compiled_loop_runs_the_python_loops_episodes_to_their_precision(method, task, rtol):
    """The networks' sums and tanh are not numpy's (cable_mj.envs.network_kernel), so the episodes
    agree in their counts and times exactly and in their floats to the network's precision."""
    python, compiled = _episodes(method, task, 130, 10.0)
    assert python.success.sum() > 100
    for name in ("success", "arrived", "broken", "arrival_time", "settling_time", "t_end"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name), err_msg=name)
    for name in ("cost", "sse", "energy_j", "mean_abs_dv", "ripple_v"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(python, name), rtol=rtol, atol=1e-12, err_msg=name)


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


@pytest.mark.parametrize("method", ["baseline", "gfs", "ppo", "qlearn"])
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


@pytest.mark.parametrize(
    "method, atol",
    [
        ("baseline", 0.0),
        ("gfs", 0.0),
        ("ppo", 5e-5),  # float32: ~1e-6 of the output, times V_max (measured: 6e-6 V)
        ("qlearn", 1e-12),  # float64 (measured: 2e-14 V)
    ],
)
def test_the_compiled_voltages_are_the_policys(method, atol):
    """On inputs beyond the scaled range too, every robot's voltage, in chunks as the loop asks."""
    params = CableParams(n_robots=5)
    inputs = np.random.default_rng(1).uniform(-1.5, 1.5, (150, 5, 4))
    policy = load_policy(method, params)
    act, weights = policy.kernel(150)
    volts = np.empty((150, 5))
    for lo in range(0, 150, 64):
        act(weights, inputs, volts, lo, min(150, lo + 64))
    np.testing.assert_allclose(volts, policy(inputs), rtol=0, atol=atol)


def test_robots_with_networks_of_different_shapes_have_no_kernel():
    """A team's networks run in one kernel only when they share their shapes, dtype and output map."""
    rng = np.random.default_rng(0)

    class Net:
        def __init__(self, hidden):
            self.form = NetworkForm(
                ((rng.normal(size=(4, hidden)), np.zeros(hidden)), (rng.normal(size=(hidden, 1)), np.zeros(1))),
                0,
                12,
                12,
            )

        def act(self, inputs):
            raise AssertionError("not called")

        def network_form(self):
            return self.form

    assert DecentralisedPolicy([Net(8), Net(8), Net(8)]).kernel(4) is not None
    assert DecentralisedPolicy([Net(8), Net(6), Net(8)]).kernel(4) is None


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


def test_the_networks_tanh_is_within_its_precision_of_tanh():
    """float64: within 2 ulp of 1 absolute (numpy's tanh as the reference); float32: within 8 ulp
    of the float64 value (measured 6.6; numpy's own float32 tanh 1.4)."""
    from cable_mj.envs.network_kernel import _tanh

    @numba.njit(error_model="numpy")
    def tanh_of(x, out):
        for i in range(x.size):
            out[i] = _tanh(x[i])

    x = np.linspace(-25.0, 25.0, 200_001)
    out = np.empty_like(x)
    tanh_of(x, out)
    assert np.abs(out - np.tanh(x)).max() <= 2 * np.finfo(np.float64).eps
    x32 = x.astype(np.float32)
    out32 = np.empty_like(x32)
    tanh_of(x32, out32)
    exact = np.tanh(x32.astype(np.float64))
    assert np.all(np.abs(out32 - exact) <= 8 * np.spacing(np.abs(exact).astype(np.float32)))
