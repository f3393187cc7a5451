"""The package's layers: imports run down the flow spec -> engine -> dataset -> analysis -> report, never up.

Each top-level package or module of gg_taichi may import only the ones listed here (ARCHITECTURE.md draws
them); a new import that runs back up the flow fails this test.
"""

import ast
from pathlib import Path

import gg_taichi

ROOT = Path(gg_taichi.__file__).parent

#: unit -> the units it may import
ALLOWED = {
    "lazy": set(),
    "theory": {"lazy"},
    "analysis": {"theory", "lazy"},
    "specs": {"theory"},
    "taichi_frontend": set(),
    "backend": {"taichi_frontend"},
    "files": set(),
    "engine": {"backend", "theory"},
    "sbm": {"backend", "engine", "theory", "lazy"},
    "harness": {"__version__", "analysis", "backend", "engine", "files", "sbm", "specs", "theory"},  # the TAMSD at run end
    "report": {"analysis", "files", "sbm", "specs", "theory"},
    "studies": {"__version__", "analysis", "backend", "engine", "files", "harness", "sbm", "specs", "theory"},
    "bench": {"backend", "engine", "files", "sbm", "theory"},
    "cli": {"__version__", "backend", "bench", "engine", "files", "harness", "report", "specs", "studies"},
    "__init__": set(),
}


def _unit(path: Path) -> str:
    return path.relative_to(ROOT).parts[0].removesuffix(".py")


def _imports() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in ROOT.rglob("*.py"):
        unit, package = _unit(path), path.relative_to(ROOT).parts[:-1]
        found = graph.setdefault(unit, set())
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                target = list(package[: len(package) - (node.level - 1)]) + (node.module or "").split(".")
                target = [t for t in target if t]
                found.update([target[0]] if target else [a.name for a in node.names])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("gg_taichi."):
                found.add(node.module.split(".")[1])
            elif isinstance(node, ast.Import):
                found.update(a.name.split(".")[1] for a in node.names if a.name.startswith("gg_taichi."))
        found.discard(unit)
    return graph


def test_every_unit_is_placed_in_a_layer():
    assert set(_imports()) <= set(ALLOWED), "a new top-level module: give it a row in ALLOWED and ARCHITECTURE.md"


def test_imports_run_down_the_flow():
    upward = {u: sorted(found - ALLOWED.get(u, set())) for u, found in _imports().items()
              if found - ALLOWED.get(u, set())}
    assert not upward, f"imports against the flow: {upward}"
