"""flightid's Python API (flightid.api): fly, validate, linearize, identify, on the linear plant."""

import json
import subprocess
import sys

import numpy as np
import pytest

import flightid
from flightid.errors import InputError
from flightid.testbed.scenario import Scenario

LINEAR = {"plant": "linear", "duration_s": 20.0}


@pytest.fixture(scope="module")
def flight():
    return flightid.fly(flight=LINEAR, estimator={"method": "wls"})


def test_fly_with_sections_returns_the_run_and_its_scores(flight):
    assert flight.scenario == Scenario().replace(flight=LINEAR, estimator={"method": "wls"})
    assert flight.result.completed and flight.folder is None and flight.label == "fly wls/linear"
    assert flight.evaluation.names == flight.parameter_names == flight.result.parameter_names
    assert flight.prediction.fit["identified"].shape == (len(flight.prediction.times_s), 3, 4)
    summary = flight.summary()
    assert summary["estimator"] == "wls" and summary["duration_s"] == 20.0
    assert summary["prediction"] == flight.prediction.summary()


def test_the_estimates_over_time_are_the_history_of_the_run(flight):
    result = flight.result
    assert list(flight.estimates) == list(result.parameter_names)
    for name, values in flight.estimates.items():
        np.testing.assert_array_equal(values, result.history[:, result.columns.index(name)])
        assert not values.flags.writeable
    np.testing.assert_array_equal(flight.times_s, np.arange(101) * 0.2)
    np.testing.assert_array_equal([values[-1] for values in flight.estimates.values()], result.final_parameters)
    np.testing.assert_array_equal(flight.history("true_p"), result.column("true_p"))
    with pytest.raises(InputError, match="no column 'p'; expected one of: time_s"):
        flight.history("p")


def test_fly_a_toml_into_a_run_folder_writes_what_flightid_fly_writes(flight, tmp_path):
    config = Scenario().replace(flight=LINEAR, estimator={"method": "wls"}).save(tmp_path / "scenario.toml")
    run = tmp_path / "run"
    flown = flightid.fly(config, out=run, flight={"duration_s": 10.0})
    assert flown.folder == run and flown.scenario.flight.duration_s == 10.0
    assert {path.name for path in run.iterdir()} == {"config.toml", "history.csv", "summary.json", "parameters.png",
                                                     "prediction.png", "roll_rate.png", "surfaces.png"}
    assert Scenario.load(run / "config.toml") == flown.scenario
    assert flown.summary() == json.loads((run / "summary.json").read_text())
    history = np.loadtxt(run / "history.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(history, flown.result.history)
    with pytest.raises(InputError, match="the folder holds files already"):
        flightid.fly(config, out=run)
    # Flown again from the run folder's own config.toml: the same run.
    again = flightid.fly(run / "config.toml")
    np.testing.assert_array_equal(again.result.history, flown.result.history)


def test_fly_refuses_what_a_scenario_file_refuses():
    with pytest.raises(InputError, match=r"fly: unknown table \[fligt\]"):
        flightid.fly(fligt=LINEAR)
    with pytest.raises(InputError, match="fly: flight.duration_s = 'long'; expected a number"):
        flightid.fly(flight={"duration_s": "long"})
    with pytest.raises(InputError, match="expected a Scenario, a path to a scenario TOML file, or None"):
        flightid.fly(42)


def test_figures_draws_the_plots_of_a_run(flight, tmp_path):
    paths = flight.figures(tmp_path / "figures")
    assert [path.name for path in paths] == ["parameters.png", "roll_rate.png", "surfaces.png", "prediction.png"]
    assert all(path.stat().st_size > 10_000 for path in paths)


def test_validate_a_flights_final_model(flight, tmp_path):
    fits = flightid.validate(flight)
    assert list(fits)[:2] == ["wls at 20 s", "trim model"] and "best output-error, validation" in fits
    np.testing.assert_allclose(fits["wls at 20 s"], flight.prediction.fit["identified"][-1], rtol=1e-12)
    np.testing.assert_allclose(fits["trim model"], 100.0, atol=1e-6)          # the linear plant is the trim model
    theta = flight.result.structure.theta_from(flight.result.final_parameters)
    as_array = flightid.validate(theta, scenario=flight.scenario, label="final")
    np.testing.assert_allclose(as_array["final"], fits["wls at 20 s"], rtol=1e-12)
    with pytest.raises(InputError, match=r"Dimensions of `model` \(4, 4\) are inconsistent. Expected \(4, 6\)"):
        flightid.validate(theta[:, :4], scenario=flight.scenario)


def test_validate_a_truth_model_json_and_a_run_folder(tmp_path):
    truth = flightid.linearize()
    assert truth.condition.name == "FC2" and truth.theta.shape == (4, 6)
    path = truth.save(tmp_path / "fc2.json")
    linear = Scenario().replace(flight={"plant": "linear"})
    fits = flightid.validate(path, scenario=linear)
    assert list(fits)[:2] == ["fc2.json", "trim model"]
    np.testing.assert_allclose(fits["fc2.json"], 100.0, atol=1e-6)
    np.testing.assert_allclose(flightid.validate(truth, scenario=linear)["truth model, FC2 (Mach 0.9, 3000 m)"],
                               100.0, atol=1e-6)
    run = flightid.fly(out=tmp_path / "run", flight={"plant": "linear", "duration_s": 10.0})
    from_folder, from_flight = flightid.validate(tmp_path / "run"), flightid.validate(run)
    np.testing.assert_allclose(from_folder["ekf at 10 s"], from_flight["ekf at 10 s"], rtol=1e-12)
    with pytest.raises(InputError, match="validate: model .*: a run folder holds config.toml and summary.json"):
        flightid.validate(tmp_path)


def test_identify_on_the_recorded_flight_reproduces_its_identifier(flight):
    from flightid.identification import identify

    assert flightid.identify is identify
    result, truth = flight.result, flight.result.truth
    y = np.column_stack([flight.history(f"measured_{state}") for state in truth.state_names])
    u = np.column_stack([flight.history(f"input_{surface}") for surface in truth.input_names])[1:]
    ell = flight.scenario.timing.identification_every      # the loop identifies at k = ell, 2 ell, ...
    recorded = flightid.identify(y, u, result.structure, method="wls", noise_std=flight.scenario.noise_model_std_si,
                                 q0=0.5 * result.structure.unknowns(truth.theta), ell=ell, first_pair=ell - 1)
    assert recorded.history.shape == (50, 12)
    np.testing.assert_allclose(recorded.history[-1], result.final_parameters, rtol=1e-12)


def test_import_flightid_stays_light():
    code = ("import sys, flightid\n"
            "heavy = [m for m in ('numba', 'jsbsim', 'scipy', 'matplotlib') if m in sys.modules]\n"
            "print(heavy)\n"
            "assert callable(flightid.fly) and 'numba' in sys.modules   # the API itself, on first use\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip() == "[]"
