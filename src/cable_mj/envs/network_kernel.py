"""Small tanh networks inside the compiled closed loop (:mod:`cable_mj.envs.compiled`): PPO's
actor and Q-learning's networks, each robot's voltage from its own input row through its own
network (or the one the team shares).

A controller opts in with ``network_form()``, its network as a
:class:`~cable_mj.envs.policy.NetworkForm`; a :class:`~cable_mj.envs.policy.DecentralisedPolicy`
of such controllers hands the loop :func:`team_kernel`.

The arithmetic is not numpy's, so the voltages agree with the Python loop's to the network's
precision, not to the bit: each unit's sum runs in input order (BLAS picks its own order), and
tanh is :func:`_tanh`'s, not numpy's SIMD loops. No fast-math, so the sums are the same on every
CPU."""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.extending import overload


def team_kernel(forms: list, which: list[int]) -> tuple | None:
    """The compiled form ``(act, weights)`` of a team whose robot i runs network ``forms[which[i]]``
    (one :class:`~cable_mj.envs.policy.NetworkForm` per distinct controller), or None when the
    networks differ in shape, dtype or output map (the Python loop serves them). The weights go as
    one flat row per network, each layer's w (in, out) then b (out,): numba's parallel loop takes
    arrays and numbers, not tuples of arrays."""
    if len({form.signature() for form in forms}) != 1:
        return None
    first = forms[0]
    flat = np.stack([np.concatenate([part.ravel() for layer in form.layers for part in layer]) for form in forms])
    shapes = np.array([w.shape for w, _ in first.layers], dtype=np.int64)
    width = int(shapes.max())
    return team_act, (flat, shapes, np.asarray(which, dtype=np.int64), width, first.hold, first.scale, first.v_max)


def _tanh(x):
    """tanh in ``x``'s own precision, fast (compiled only: :func:`_tanh_overload`): float32 by a
    rational function; float64 as (1 - e) / (1 + e), e = exp(-2|x|) by :func:`_exp_minus` (the
    cancellation in 1 - e near 0 costs relative, not absolute, precision). Both vectorise, where
    libm's tanh and exp are a call per value. Their errors: tests/test_compiled.py."""
    raise NotImplementedError


#: Eigen's float32 tanh (``ptanh_float``): x p(x^2) / q(x^2) on [-C, C], +-1 to float32 beyond.
_CLAMP = np.float32(7.90531110763549805)
_P = tuple(
    np.float32(c)
    for c in (
        -2.76076847742355e-16,
        2.00018790482477e-13,
        -8.60467152213735e-11,
        5.12229709037114e-08,
        1.48572235717979e-05,
        6.37261928875436e-04,
        4.89352455891786e-03,
    )
)
_Q = tuple(
    np.float32(c) for c in (1.19825839466702e-06, 1.18534705686654e-04, 2.26843463243900e-03, 4.89352518554385e-03)
)


#: exp(-k / 4) for k = 0 .. 160, and 1 / j! for the Taylor terms of exp(-r), r in [0, 1/4).
_EXP_STEPS = np.array([math.exp(-k / 4.0) for k in range(161)])  # libm: numpy's exp differs by CPU
_TAYLOR = tuple(1.0 / math.factorial(j) for j in range(13))


@numba.njit(error_model="numpy", cache=True, inline="always")
def _exp_minus(t):
    """exp(-t) for t >= 0, within 2 ulp (a table step times a degree-12 Taylor polynomial;
    exp(-40) beyond t = 40, where tanh is 1 in float64 already)."""
    t = min(t, 40.0)
    step = int(t * 4.0)
    r = -(t - step * 0.25)
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12 = _TAYLOR
    p = (
        (
            (((((((((c12 * r + c11) * r + c10) * r + c9) * r + c8) * r + c7) * r + c6) * r + c5) * r + c4) * r + c3) * r
            + c2
        )
        * r
        + c1
    ) * r + c0
    return _EXP_STEPS[step] * p


@overload(_tanh, inline="always")
def _tanh_overload(x):
    if isinstance(x, types.Float) and x.bitwidth == 32:
        p0, p1, p2, p3, p4, p5, p6 = _P
        q0, q1, q2, q3 = _Q

        def rational(x):
            x = min(max(x, -_CLAMP), _CLAMP)
            x2 = x * x
            p = ((((((p0 * x2 + p1) * x2 + p2) * x2 + p3) * x2 + p4) * x2 + p5) * x2 + p6) * x
            return p / (((q0 * x2 + q1) * x2 + q2) * x2 + q3)

        return rational

    def from_exp(x):
        e = _exp_minus(2.0 * abs(x))
        return np.copysign((1.0 - e) / (1.0 + e), x)

    return from_exp


@numba.njit(error_model="numpy", cache=True)
def team_act(weights, inputs, volts, lo, hi):
    """Every robot's voltage in episodes lo..hi-1 (:mod:`cable_mj.envs.compiled`'s ``act``): robot i's
    from its own input row through network ``which[i]``, a layer at a time for all those episodes
    (each unit's inner loop runs over the episodes, so it vectorises). ``error_model="numpy"``: a
    division that cannot fail needs no check, so the float32 tanh vectorises too."""
    flat, shapes, which, width, hold, scale, v_max = weights
    rows = hi - lo
    h, g = np.empty((width, rows), flat.dtype), np.empty((width, rows), flat.dtype)
    last = len(shapes) - 1
    for i in range(inputs.shape[1]):
        params = flat[which[i]]
        size = inputs.shape[2]
        for k in range(size):
            for r in range(rows):
                h[k, r] = inputs[lo + r, i, k]
        start = 0
        for layer in range(len(shapes)):
            out = shapes[layer, 1]
            w, bias = params[start : start + size * out], params[start + size * out : start + (size + 1) * out]
            _products(w, h, g, size, out, rows)
            for o in range(out):
                unit = g[o]
                for r in range(rows):
                    unit[r] += bias[o]
                if layer < last:
                    _tanh_in_place(unit)
            h, g, start, size = g, h, start + (size + 1) * out, out
        for r in range(rows):
            volts[lo + r, i] = min(max(hold + scale * np.float64(h[0, r]), -v_max), v_max)


@numba.njit(error_model="numpy", cache=True)
def _tanh_in_place(values):
    """Its own function, not inlined: inlined into :func:`team_act`'s loops, LLVM did not
    vectorise it, and float64's tanh was then most of the kernel's time."""
    for r in range(values.size):
        values[r] = _tanh(values[r])


@numba.njit(error_model="numpy", cache=True, inline="always")
def _products(w, h, g, size, out, rows):
    """g[o, r] = sum over k, in order, of w[k * out + o] * h[k, r]: four units at a time, so that
    each row of h is read once for four units, not four times."""
    quads = out - out % 4
    for o in range(0, quads, 4):
        u0, u1, u2, u3 = g[o], g[o + 1], g[o + 2], g[o + 3]
        u0[:], u1[:], u2[:], u3[:] = 0.0, 0.0, 0.0, 0.0
        for k in range(size):
            j, below = k * out + o, h[k]
            w0, w1, w2, w3 = w[j], w[j + 1], w[j + 2], w[j + 3]
            for r in range(rows):
                x = below[r]
                u0[r] += w0 * x
                u1[r] += w1 * x
                u2[r] += w2 * x
                u3[r] += w3 * x
    for o in range(quads, out):
        unit = g[o]
        unit[:] = 0.0
        for k in range(size):
            weight, below = w[k * out + o], h[k]
            for r in range(rows):
                unit[r] += weight * below[r]
