"""Test-session setup: headless software rendering and passive OpenMP threads, chosen before
anything imports mujoco, numba or torch."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as cable_mj/__init__.py, in case torch loads first

# Under pytest-xdist (make test runs one worker per core) each worker compiles into a numba cache
# of its own: two processes compiling the same kernels into one cache race on its index.
if os.environ.get("PYTEST_XDIST_WORKER") and "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(
        os.path.expanduser("~"), ".cache", "cable_mj", f"pytest-{os.environ['PYTEST_XDIST_WORKER']}"
    )


def pytest_collection_modifyitems(items):
    """The tests marked ``long`` first (a stable sort): pytest-xdist hands tests out in this order."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)
