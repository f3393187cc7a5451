"""A package's public names, each loaded from its submodule on first use (PEP 562).

So that importing a package costs only what its caller uses: validation reads ``theory.geometry``
without SciPy, and the report reads the SBM's law without Taichi.
"""

import importlib


def exports(package: str, homes: dict[str, str]):
    """``(__getattr__, __dir__, __all__)`` for ``package`` whose names live in ``homes``: name -> submodule."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name):
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{homes[name]}", package), name)
        namespace[name] = value  # later lookups are plain attribute reads
        return value

    def __dir__():
        return sorted(set(namespace) | set(homes))

    return __getattr__, __dir__, sorted(homes)
