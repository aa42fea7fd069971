"""--airframe: a run of the augmented F-16 is scored against the augmented airframe's truth model."""

import json

import numpy as np
import pytest

from flightid.aircraft import build_truth_model
from flightid.cli import main
from flightid.testbed.parts import identified_structure
from flightid.testbed.scenario import Scenario


def trim_unknowns(airframe: str) -> np.ndarray:
    truth = build_truth_model(airframe=airframe)
    return identified_structure(Scenario(), truth).unknowns(truth.theta)


@pytest.mark.parametrize("plant", ["linear", pytest.param("jsbsim", marks=pytest.mark.jsbsim)])
def test_an_augmented_run_is_scored_against_the_augmented_truth_model(plant, tmp_path, capsys):
    out = tmp_path / "fly"
    assert main(["fly", "--plant", plant, "--airframe", "augmented", "--duration", "20", "--out", str(out)]) == 0
    first_line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("ekf on the"))
    assert f"on the {plant} plant, f16 augmented airframe at FC2 (Mach 0.9, 3000 m)" in first_line, first_line
    assert Scenario.load(out / "config.toml").flight.airframe == "augmented"
    summary = json.loads((out / "summary.json").read_text())
    augmented, bare = trim_unknowns("augmented"), trim_unknowns("bare")
    np.testing.assert_allclose(summary["parameters"]["trim"], augmented, rtol=1e-12)
    np.testing.assert_allclose(summary["parameters"]["true"], augmented, rtol=1e-12)
    assert np.max(np.abs(augmented - bare) / np.abs(bare)) > 0.5        # the two are far apart
    if plant == "linear":
        # The plant is the augmented truth model, so its reachable model is that model and the
        # validation set is flown on it: the trim model predicts it perfectly.
        np.testing.assert_allclose(summary["parameters"]["reachable"], augmented, rtol=1e-6, atol=1e-9)
        assert np.min(summary["prediction"]["fit_percent"]["trim"]) > 99.9


def test_the_flying_commands_take_the_aircraft_and_its_airframe(tmp_path, capsys):
    from flightid.cli import build_parser

    parser = build_parser()
    for command in ("fly", "compare", "campaign", "faults"):
        args = parser.parse_args([command, "--aircraft", "f16", "--airframe", "augmented"])
        assert (args.aircraft, args.airframe) == ("f16", "augmented")
        args = parser.parse_args([command])
        assert args.aircraft is None and args.airframe is None      # the --config file's, or the default
    for command in ("fly", "compare"):
        out = tmp_path / command
        assert main([command, "--plant", "linear", "--aircraft", "c172", "--duration", "1", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert "--aircraft: unknown aircraft 'c172'; expected a model of the jsbsim wheel: 737, " in err
        assert len(err.splitlines()) == 1
        assert not out.exists()
