"""Public names of a subpackage, imported from their modules on first use (PEP 562).

``from flightid.identification import MinimumVariance`` works as usual, but importing a module of
a subpackage (``flightid.testbed.scenario``, ``flightid.identification.registry``) no longer
imports all of its siblings: numba, SciPy and JSBSim take about a second together, and the
command line should answer ``--help`` and argument errors without them.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def lazy_exports(package: str, modules: Mapping[str, tuple[str, ...]]) -> tuple[Callable, Callable, list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package``, whose public names live in
    ``modules``: ``{"module": ("Name", ...)}``, module names relative to the package, or a full
    ``flightid.`` name for a name the package shares with another."""
    where = {name: module if module.startswith("flightid.") else f"{package}.{module}"
             for module, names in modules.items() for name in names}

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(where[name]), name)

    def __dir__() -> list[str]:
        return sorted(where)

    return __getattr__, __dir__, sorted(where)
