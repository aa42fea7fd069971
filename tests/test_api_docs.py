"""The API reference (docs/api) builds from the docstrings with no warning, nitpicky: every
cross-reference resolves and every docstring is valid reST."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "docs" / "api"


def test_the_api_reference_builds_without_a_warning(tmp_path):
    if importlib.util.find_spec("sphinx") is None:
        pytest.fail("sphinx is not installed: pip install -e '.[test]'")
    warnings = tmp_path / "warnings.txt"
    run = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-E", "-q", "-b", "html",
                          "-w", str(warnings), "-d", str(tmp_path / "doctrees"), str(SOURCE), str(tmp_path / "html")],
                         capture_output=True, text=True)
    assert run.returncode == 0 and not warnings.read_text().strip(), warnings.read_text() + run.stdout + run.stderr
    page = (tmp_path / "html" / "index.html").read_text()
    documented = ["flightid.api.fly", "flightid.api.Flight", "flightid.api.validate", "flightid.api.linearize",
                  "flightid.identification.recorded.identify", "flightid.testbed.scenario.Scenario",
                  "flightid.testbed.records.RunResult", "flightid.evidence.evaluation.Evaluation",
                  "flightid.evidence.predictions.Prediction", "flightid.evidence.validation_set.ValidationSet",
                  "flightid.identification.structure.ParameterStructure",
                  "flightid.identification.base.RecursiveEstimator",
                  "flightid.identification.minimum_variance.MinimumVariance",
                  "flightid.identification.kalman.ExtendedKalman", "flightid.control.base.ControlLaw",
                  "flightid.control.model_following.ModelFollowingController",
                  "flightid.aircraft.truth_model.TruthModel"]
    assert [name for name in documented if f'id="{name}"' not in page] == []
