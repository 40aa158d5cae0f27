"""libm's functions where a transcendental shapes an episode: the same bits as Python's math
module (libm) on every CPU, and numpy's results to within a few ulps (numpy's own SIMD loops
differ in the last bit on CPUs with AVX-512, for a few per cent of arguments: the samples are
large enough that numpy's functions in place of libm's would fail there)."""

import math

import numpy as np

from cable_mj.physics import kernels, libm


def test_the_angle_is_libms_atan2_to_the_bit():
    rng = np.random.default_rng(0)
    y, x = rng.uniform(-1, 1, (2, 400, 5))
    angle = kernels.atan2(y, x)
    assert angle.shape == (400, 5)
    assert all(a == math.atan2(b, c) for a, b, c in zip(angle.ravel(), y.ravel(), x.ravel()))
    assert kernels.atan2(-0.0, -1.0) == -math.pi  # the edge observations map to +pi
    np.testing.assert_allclose(angle, np.arctan2(y, x), rtol=1e-15, atol=0)


def test_exp_is_libms_and_keeps_the_shape():
    x = np.random.default_rng(1).uniform(-5, 5, (300, 7))
    out = libm.exp(x)
    assert out.shape == (300, 7) and all(a == math.exp(b) for a, b in zip(out.ravel(), x.ravel()))
    np.testing.assert_allclose(out, np.exp(x), rtol=1e-15, atol=0)
    assert libm.exp(np.empty(0)).shape == (0,)


def test_geomspace_is_numpys_arithmetic_on_libm():
    for start, stop, num in [(0.05, 0.2, 7), (0.5, 4.0, 900), (2.0, 3.0, 2), (1.0, 1000.0, 1)]:
        out = libm.geomspace(start, stop, num)
        assert len(out) == num and out[0] == start and (num == 1 or out[-1] == stop)
        exponents = np.linspace(math.log10(start), math.log10(stop), num)
        assert all(v == math.pow(10.0, e) for v, e in zip(out[1:-1], exponents[1:-1]))
        np.testing.assert_allclose(out, np.geomspace(start, stop, num), rtol=1e-15, atol=0)


def test_the_memorys_log_is_libms_to_the_bit():
    x = np.random.default_rng(2).uniform(1e-3, 30.0, (3000, 5))
    out = kernels.log(x)
    assert out.shape == (3000, 5) and all(a == math.log(b) for a, b in zip(out.ravel(), x.ravel()))
    np.testing.assert_allclose(out, np.log(x), rtol=1e-15, atol=0)


def test_the_critics_log10_is_libms_and_keeps_the_shape():
    x = np.random.default_rng(3).uniform(0.01, 40.0, (200, 3))
    out = kernels.log10(x)
    assert out.shape == (200, 3) and all(a == math.log10(b) for a, b in zip(out.ravel(), x.ravel()))
    np.testing.assert_allclose(out, np.log10(x), rtol=1e-15, atol=0)
