"""The JIT cache never serves stale code: every cached kernel calls only kernels of its own
file (numba keys a cache on the defining file alone; a kernel that calls another file's is
compiled in each process instead), and an edit to the physics takes effect in the next process."""

from __future__ import annotations

import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher
from numba.np.ufunc.gufunc import GUFunc

import cable_mj


def _jitted(obj):
    """The Python function behind a numba dispatcher or gufunc, else None."""
    if isinstance(obj, CPUDispatcher):
        return obj.py_func
    if isinstance(obj, GUFunc):
        return obj.gufunc_builder.py_func
    return None


def _cached(obj) -> bool:
    """Whether numba keeps the kernel's machine code on disk (``cache=True``)."""
    if isinstance(obj, CPUDispatcher):
        return not isinstance(obj._cache, NullCache)
    return bool(obj.gufunc_builder.cache)


def _callees(func):
    """Jitted objects a function's code names, directly or as ``module.attribute``."""
    names = set(func.__code__.co_names)
    for const in func.__code__.co_consts:  # nested code (comprehensions, closures)
        if isinstance(const, types.CodeType):
            names |= set(const.co_names)
    found = []
    for name in names:
        obj = func.__globals__.get(name)
        if isinstance(obj, types.ModuleType):
            found += [getattr(obj, attr) for attr in names if _jitted(getattr(obj, attr, None))]
        elif _jitted(obj):
            found.append(obj)
    return found


def test_no_cached_kernel_reaches_a_kernel_of_another_module():
    offenders = []
    for info in pkgutil.walk_packages(cable_mj.__path__, "cable_mj."):
        try:
            module = importlib.import_module(info.name)
        except ModuleNotFoundError:
            if info.name.startswith("cable_mj.integrations."):
                continue  # an RL library's adapter, whose optional extra is not installed (no kernels there)
            raise
        for name, obj in vars(module).items():
            func = _jitted(obj)
            if func is None or func.__module__ != module.__name__ or not _cached(obj):
                continue
            offenders += [
                f"{module.__name__}.{name} -> {_jitted(c).__module__}.{_jitted(c).__name__}"
                for c in _callees(func)
                if _jitted(c).__module__ != module.__name__
            ]
    assert offenders == []


SCRIPT = """
import numpy as np
from cable_mj.physics.params import CableParams
from cable_mj.envs.policy import baseline_policy
from cable_mj.envs.rollout import run_episodes
p = CableParams(n_robots=3, episode_s=0.2, hold_s=0.1)
print(repr(float(run_episodes(p, baseline_policy(p), [[0.1, 0.0]]).cost[0])))
"""


def _cost(src: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_NUM_THREADS": "1"}
    env.pop("NUMBA_CACHE_DIR", None)  # the copy's own __pycache__, whatever cache the session uses
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip()


@pytest.mark.slow
@pytest.mark.long
def test_an_edit_to_the_physics_takes_effect_in_the_next_process(tmp_path):
    package = Path(cable_mj.__file__).parent
    shutil.copytree(package, tmp_path / "cable_mj")  # with its __pycache__: the copy starts warm
    before = _cost(tmp_path)
    assert list((tmp_path / "cable_mj" / "physics" / "__pycache__").glob("kernels.*.nbi"))  # the kernels are cached
    kernels = tmp_path / "cable_mj" / "physics" / "kernels.py"
    law = "return k * (ell - l0) if ell > l0 else 0.0"
    text = kernels.read_text()
    assert law in text
    kernels.write_text(text.replace(law, "return 2.0 * k * (ell - l0) if ell > l0 else 0.0"))
    after = _cost(tmp_path)
    assert after != before
    kernels.write_text(text)  # and back: the original physics again
    assert _cost(tmp_path) == before
