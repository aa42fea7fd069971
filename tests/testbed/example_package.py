"""The example package of docs/extending.md, made importable and "installed" for a test without pip.

``examples/flightid_example`` goes on ``sys.path`` (its ``module:Class`` names); for its entry
points a ``dist-info`` folder with the ``entry_points.txt`` its ``pyproject.toml`` declares is
written into a temporary folder on ``sys.path``, where importlib.metadata finds it as it finds an
installed distribution.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "flightid_example"
RLS = "flightid_example.rls:ForgettingRLS"
LAW = "flightid_example.laws:FixedGainLaw"


def entry_points_text() -> str:
    """``entry_points.txt`` of the groups the example's pyproject.toml declares."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    lines = []
    for group, entries in project["entry-points"].items():
        lines += [f"[{group}]", *(f"{name} = {value}" for name, value in entries.items()), ""]
    return "\n".join(lines)


def install_example(monkeypatch, site: Path) -> dict[str, str]:
    """Put the example on ``sys.path`` and its distribution metadata in ``site`` (also on it);
    the environment a subprocess needs to see the same (``PYTHONPATH``)."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    dist_info = site / f"flightid_example-{project['version']}.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                        f"Version: {project['version']}\n")
    (dist_info / "entry_points.txt").write_text(entry_points_text())
    monkeypatch.syspath_prepend(str(EXAMPLE))
    monkeypatch.syspath_prepend(str(site))
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(EXAMPLE)])}
