"""pyproject.toml declares only what the package imports, and everything it imports from outside."""

import ast
import sys
from pathlib import Path

import pytest

import gg_taichi

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(gg_taichi.__file__).parent

#: distribution name (lower case) -> the module it is imported as, where they differ
IMPORT_NAME = {"pyyaml": "yaml", "dask[distributed]": "distributed", "netcdf4": "netCDF4"}


def _declared() -> set[str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = set()
    for d in deps:
        name = d.split(">")[0].split("<")[0].split("=")[0].split(";")[0].strip().lower()
        names.add(IMPORT_NAME.get(name, name))
    return names


def _imported() -> set[str]:
    mods = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                mods.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module.split(".")[0])
    return {m for m in mods if m not in sys.stdlib_module_names and m not in {"gg_taichi", "pydantic_core"}}


def test_every_declared_dependency_is_imported():
    assert _declared() - _imported() == set()


def test_every_third_party_import_is_declared():
    assert _imported() - _declared() == set()
