"""libm's exp and powers of ten over small arrays: the same bits on every CPU.

numpy picks a ufunc's SIMD loop by CPU, and on one with AVX-512 some float64 loops (exp, log,
power, arctan2) differ from libm's in the last bit. A drawn mass or a grid of motor speeds would
then differ by CPU, and a chaotic episode carries that bit into another outcome
(docs/reproducibility.md). These go through Python's math module (libm), element by element:
they serve the per-episode draws and the physics map's grid, tens to thousands of numbers. What
runs every period takes numba ufuncs instead: the observed angle
:func:`cable_mj.physics.kernels.atan2`, the memory's :func:`~cable_mj.physics.kernels.log`, the
privileged critic's :func:`~cable_mj.physics.kernels.log10`."""

from __future__ import annotations

import math

import numpy as np


def exp(x: np.ndarray) -> np.ndarray:
    """``np.exp(x)`` with libm's exp."""
    return _each(math.exp, x)


def _each(fn, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.array([fn(v) for v in x.ravel().tolist()], dtype=float).reshape(x.shape)


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``np.geomspace(start, stop, num)`` for positive ends, with libm's log10 and pow: numpy's
    arithmetic (ten to the power of a linspace of the ends' exponents, the ends set exactly)."""
    out = _each(lambda e: math.pow(10.0, e), np.linspace(math.log10(start), math.log10(stop), num))
    if num > 1:
        out[-1] = stop
    if num > 0:
        out[0] = start
    return out
