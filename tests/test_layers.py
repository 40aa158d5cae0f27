"""The package's floors: each layer imports only the layers below it, no module needs another to
be imported first (no import cycle), the top level stays small, and every 0.1 import path still
resolves to the module it moved to."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import cable_mj
from cable_mj.compat import MOVED

SRC = Path(cable_mj.__file__).parent
#: Bottom to top: a module may import its own layer and the ones before it.
LAYERS = ("io", "physics", "envs", "methods", "reports", "integrations", "commands")


def _imports(path: Path) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += [(node.lineno, node.module)] + [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
    return [(line, name) for line, name in found if name.startswith("cable_mj.")]


def test_each_layer_imports_only_the_layers_below_it():
    upward = []
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC).parts
        if len(parts) < 2 or parts[0] not in LAYERS:
            continue
        mine = LAYERS.index(parts[0])
        for line, name in _imports(path):
            layer = name.split(".")[1]
            if layer in LAYERS and LAYERS.index(layer) > mine:
                upward.append(f"{'/'.join(parts)}:{line} imports {name}")
    assert upward == []


def test_the_top_level_keeps_at_most_fifteen_modules():
    assert len(list(SRC.glob("*.py"))) <= 15


def _module_name(path: Path) -> str:
    parts = ("cable_mj", *path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_no_import_cycle_at_module_level():
    """The graph of the imports each module runs when it is loaded (not those inside functions,
    which run later) has no cycle: any module imports first, on its own."""
    modules = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        found = set()
        for node in top:
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found |= {f"{node.module}.{a.name}" for a in node.names} | {node.module}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        # importing a.b.c runs the packages a.b and a on the way
        graph[name] = {m for f in found for m in modules if f == m or f.startswith(m + ".")} - {name}
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}  # a package's own parents
    state, cycle = {}, []

    def visit(node, trail):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycle.append(trail[trail.index(nxt) :] + [nxt] if nxt in trail else [node, nxt])
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycle == []


def test_every_old_import_path_gives_the_moved_module_and_says_where():
    """In a fresh interpreter, so each old path is imported for the first time."""
    code = (
        "import importlib, json, sys, warnings\nimport cable_mj\nfrom cable_mj.compat import MOVED\nbad = []\n"
        "for old, new in MOVED.items():\n"
        "    with warnings.catch_warnings(record=True) as caught:\n"
        "        warnings.simplefilter('always')\n"
        "        module = importlib.import_module(f'cable_mj.{old}')\n"
        "    said = any(w.category is DeprecationWarning and f'cable_mj.{new}' in str(w.message) for w in caught)\n"
        "    moved = importlib.import_module(f'cable_mj.{new}')\n"
        "    if module is not moved or module.__spec__.name != moved.__name__ or not said:\n"
        "        bad.append(old)\n"
        "print(json.dumps(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert len(MOVED) >= 40


def test_the_gymnasium_names_of_the_old_envs_module_still_resolve():
    from cable_mj.envs.gymnasium import CableEnv

    with pytest.warns(DeprecationWarning, match="cable_mj.envs.gymnasium.CableEnv"):
        from cable_mj.envs import CableEnv as old
    assert old is CableEnv
    with pytest.raises(AttributeError):
        cable_mj.envs.no_such_name  # noqa: B018
