"""Package data ``cable_mj.models``: the committed MJCF models (``cable3.xml``, ``cable5.xml``).

This directory stays at the repository root, where ``python -m mujoco.viewer --mjcf
models/cable5.xml`` finds it; ``pyproject.toml`` maps it into the package (``package-dir``), so
an installed wheel carries it and :func:`cable_mj.package_data.models_dir` finds it.
"""
