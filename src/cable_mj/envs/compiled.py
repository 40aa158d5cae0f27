"""The closed loop compiled end to end: a policy that runs inside numba and the twin's control
periods in one parallel call per :data:`PERIODS_PER_CALL` periods, so no Python runs between
them and the threads meet once per call, not once per period.

A team policy opts in with ``kernel(batch)``, returning ``(act, weights)``: ``act`` a
``numba.njit`` function ``act(weights, inputs, volts, lo, hi)`` that writes the voltages
(B, N) of episodes lo..hi-1 from the inputs (B, N, 4), each robot's from its own row alone (the
decentralisation contract, as in :mod:`cable_mj.envs.policy`); or None when it cannot run
that batch. A period is :func:`cable_mj.physics.kernels.period_rows`, the step
:meth:`BatchEnv.step` takes, on the sensor noise's draws in the order the Python loop draws
them, and the angle from libm's ``atan2`` as the Python loop's (:func:`kernels.atan2`); so the
episodes are the Python loop's, to the bit, where ``act`` computes what the policy's call does
(the hand rule, the GFS). The networks (PPO's actor, Q-learning's:
:mod:`cable_mj.envs.network_kernel`) agree to their precision instead."""

from __future__ import annotations

import numba
import numpy as np

from cable_mj.physics import kernels
from cable_mj.physics.twin import kernel_threads

#: Periods per compiled call: long enough that the call's cost is nothing, short enough that the
#: noise draws of a call stay small (B x N x 4 per period).
PERIODS_PER_CALL = 50


def kernel_of(env, policy):
    """``policy``'s compiled form for ``env``'s batch, or None when either cannot run compiled:
    a policy without ``kernel``, or an env :meth:`~cable_mj.envs.batch.BatchEnv.kernel_view` refuses."""
    kernel = getattr(policy, "kernel", None)
    if kernel is None or not env.compilable:
        return None
    return kernel(env.batch)


def run_periods(env, kernel, inputs: np.ndarray, periods: int) -> None:
    """Step ``env`` (just reset; ``inputs`` its first observations) for up to ``periods`` control
    periods under ``kernel`` (:func:`kernel_of`), each chunk of episodes stopping once none of
    its episodes runs."""
    act, weights = kernel
    loop = _loop(act)
    view = env.kernel_view()
    batch, n = inputs.shape[:2]
    inputs, volts = np.ascontiguousarray(inputs), np.empty((batch, n))
    progress, broken, inside = np.empty(batch), np.empty(batch, np.bool_), np.empty(batch)
    scratch = kernels.period_scratch(batch, n)
    with kernel_threads(batch, env.backend.threads):
        size = chunk_size(batch, numba.get_num_threads())
        for first in range(0, periods, PERIODS_PER_CALL):
            noise = env.noise_draws(min(PERIODS_PER_CALL, periods - first))
            loop(view, weights, env.noise, noise, inputs, volts, progress, broken, inside, scratch, size)
            if not env.running.any():
                return


def chunk_size(batch: int, threads: int) -> int:
    """Episodes per chunk: at most :data:`~cable_mj.physics.kernels.CHUNK`, in a number of chunks
    that the threads share evenly (numba hands each thread an equal run of them), so that no
    thread idles through the others' last chunk: 456 episodes on 2 threads are 8 chunks of 57,
    not 7 of 64 and one of 8."""
    chunks = threads * -(-batch // (threads * kernels.CHUNK))
    return -(-batch // chunks)


@numba.njit(error_model="numpy", cache=True)
def baseline_act(weights, inputs, volts, lo, hi):
    """The hand rule's :meth:`~cable_mj.envs.policy.BaselineController.act` for every robot of
    episodes lo..hi-1, in the same arithmetic (here, not beside it, so that the CLI imports no numba)."""
    scale, hold, gain, v_max = weights
    for b in range(lo, hi):
        for i in range(inputs.shape[1]):
            volts[b, i] = min(max(hold + gain * (inputs[b, i, 0] * scale), -v_max), v_max)


_LOOPS: dict = {}


def _loop(act):
    """The compiled loop for policies of kind ``act``, built once per process and kind. Not
    cached on disk: numba's cache would miss an edit to :mod:`~cable_mj.physics.kernels`."""
    if act not in _LOOPS:

        @numba.njit(error_model="numpy", parallel=True)
        def loop(view, weights, noise_std, noise, inputs, volts, progress, broken, inside, scratch, size):
            """``len(noise)`` periods of every chunk of ``size`` episodes in place, a chunk's
            periods on one thread (its episodes need nothing of the others'), until its episodes end."""
            system, state, control, settings = view
            live, batch = control[4], inputs.shape[0]
            for chunk in numba.prange((batch + size - 1) // size):
                lo, hi = chunk * size, min(batch, (chunk + 1) * size)
                for k in range(len(noise)):
                    if not live[lo:hi].any():
                        break
                    act(weights, inputs, volts, lo, hi)
                    kernels.period_rows(
                        lo,
                        hi,
                        system,
                        state,
                        control,
                        settings,
                        volts,
                        noise_std,
                        noise[k],
                        inputs,
                        progress,
                        broken,
                        inside,
                        scratch,
                    )

        _LOOPS[act] = loop
    return _LOOPS[act]
