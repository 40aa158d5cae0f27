"""Package data ``cable_mj.controllers``: the shipped trained controllers (JSON, Q-tables).

This directory stays at the repository root; ``pyproject.toml`` maps it into the package
(``package-dir``), so an installed wheel carries it and :func:`cable_mj.controller_io.shipped_path`
finds it.
"""
