"""The validation set and what a run's models predict on it: the aircraft as it is, the input the
identifier is given, the models and ceilings scored."""

import json

import numpy as np
import pytest

from flightid.aircraft.flight import JSBSimFlight
from flightid.cli import main
from flightid.evidence.evaluation import evaluation_of
from flightid.evidence.predictions import predict
from flightid.evidence.validation_set import GROUPS, manoeuvres, validation_set
from flightid.testbed.loop import run_scenario
from flightid.testbed.scenario import Scenario

LINEAR = Scenario().replace(flight={"plant": "linear"})
LOSS = {"aileron_effectiveness": 0.5, "aileron_loss_time_s": 30.0}


@pytest.fixture(scope="module")
def truth():
    from flightid.aircraft import build_truth_model

    return build_truth_model()


def test_the_manoeuvres_are_fresh_realisations_other_waveforms_and_smaller_ones():
    flown = manoeuvres(Scenario().excitation, dt=0.2)
    assert [m.group for m in flown] == ["regime", "regime", "other", "other", "small", "small"]
    regime = [m for m in flown if m.group == "regime"]
    assert all(m.kind == "multisine" and m.amplitude_deg == (3.0, 15.0) for m in regime)
    assert len({(m.period_s, m.band_hz) for m in regime + [Scenario().excitation]}) == 3      # none is the flight's
    assert {m.kind for m in flown if m.group == "other"} == {"3211", "doublet"}
    assert all(m.amplitude_deg == (1.5, 7.5) for m in flown if m.group == "small")
    quiet = manoeuvres(Scenario().replace(excitation={"kind": "none"}).excitation, dt=0.2)
    assert [m.kind for m in quiet if m.group == "regime"] == ["none"]                        # the pilot's wave alone


def test_on_the_linear_plant_the_trim_model_predicts_every_flight_exactly(truth):
    validation = validation_set(LINEAR)
    assert validation.groups == GROUPS and all(f.end_reason == "completed" for f in validation.flights)
    np.testing.assert_allclose(validation.score(truth.theta)["fit"], 100.0, atol=1e-6)
    np.testing.assert_allclose(validation.score(truth.theta)["nrmse"], 0.0, atol=1e-8)
    # one set per aircraft, whatever the run: the seed, length, noise and estimator do not change it
    again = LINEAR.replace(flight={"seed": 5, "duration_s": 300.0}, noise={"scale": 2.0}, estimator={"method": "wls"})
    assert validation_set(again) is validation


def test_the_validation_aircraft_is_the_aircraft_as_it_is(truth):
    faults = LINEAR.replace(faults=LOSS).faults
    before, after = validation_set(LINEAR, aircraft=faults.aircraft_at(10.0)), validation_set(
        LINEAR, aircraft=faults.aircraft_at(40.0))
    assert before is validation_set(LINEAR)
    changed = faults.changed_model(truth.theta, n_states=4)
    np.testing.assert_allclose(changed[:, 4], 0.5 * truth.theta[:, 4])
    np.testing.assert_allclose(after.score(changed)["fit"], 100.0, atol=1e-6)
    trim_after = after.score(truth.theta)["fit"]
    assert np.all(trim_after[:, 0] < 90.0)                      # the trim model does not know the loss


def test_the_identifier_is_given_where_the_surfaces_went(truth):
    result = run_scenario(LINEAR.replace(flight={"duration_s": 40.0}, faults=LOSS), truth=truth)
    command, identified = result.column("control_aileron"), result.column("input_aileron")
    assert np.isnan(identified[0])
    later = result.column("time_s")[:-1] >= 30.0
    # the loss is aerodynamic: the actuator went where it was commanded, the aircraft felt half of it
    np.testing.assert_allclose(identified[1:][later], command[:-1][later] / 0.5, rtol=1e-12)
    np.testing.assert_allclose(identified[1:][~later], command[:-1][~later], rtol=1e-12)
    commanded = run_scenario(LINEAR.replace(flight={"duration_s": 40.0}, faults=LOSS,
                                            estimator={"input": "command"}), truth=truth)
    np.testing.assert_allclose(commanded.column("input_aileron")[1:], identified[1:], rtol=1e-9)


def test_after_a_change_the_reachable_model_and_the_trim_reference_are_the_changed_aircraft(truth):
    # (the reachable model is fitted to the true states, so the noise does not move it)
    result = run_scenario(LINEAR.replace(flight={"duration_s": 90.0}, faults=LOSS), truth=truth)
    scored = evaluation_of(result)
    b11 = result.parameter_names.index("b11")
    np.testing.assert_allclose(scored.trim[0, b11], truth.B[0, 0])                   # at 20 s, before the loss
    np.testing.assert_allclose(scored.trim[-1, b11], 0.5 * truth.B[0, 0])            # at the end, after it
    np.testing.assert_allclose(scored.reachable[-1], scored.trim[-1], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(scored.reachable[0], scored.trim[0], rtol=1e-6, atol=1e-9)
    prediction = predict(result)
    assert prediction.changed_at_s == 30.0
    np.testing.assert_allclose(prediction.ceilings["trim, changed"], 100.0, atol=1e-6)
    assert np.all(prediction.fit["trim"][0] > 99.999) and np.all(prediction.fit["trim"][-1][:, 0] < 90.0)
    np.testing.assert_allclose(prediction.fit["reachable"][0], 100.0, atol=1e-4)
    # The paper's structure takes the r and phi rows from the trim model, and the loss changes their
    # aileron entries too: after it, no model of that structure predicts the aircraft exactly ...
    assert np.all(prediction.fit["reachable"][-1][:, 1] < 90.0)
    # ... while with every row identified the reachable model is the changed aircraft again.
    every_row = run_scenario(LINEAR.replace(flight={"duration_s": 90.0}, faults=LOSS,
                                            estimator={"rows": ["p", "r", "beta", "phi"]}), truth=truth)
    np.testing.assert_allclose(predict(every_row, ceilings=False).fit["reachable"], 100.0, atol=1e-4)


def test_a_linear_run_scores_its_models_and_the_ceilings(truth):
    result = run_scenario(LINEAR.replace(flight={"duration_s": 60.0}), truth=truth)
    prediction = predict(result)
    assert prediction.groups == GROUPS and list(prediction.times_s) == [20.0, 60.0]
    for model in ("identified", "trim", "reachable"):
        assert prediction.fit[model].shape == prediction.nrmse[model].shape == (2, 3, 4)
    np.testing.assert_allclose(prediction.fit["trim"], 100.0, atol=1e-6)
    assert set(prediction.ceilings) == {"best output-error, training", "best equation-error, validation",
                                        "best output-error, validation"}
    np.testing.assert_allclose(prediction.ceilings["best equation-error, validation"], 100.0, atol=1e-6)
    # the identified model converges toward the truth: its fit grows, the one-step error falls
    identified = prediction.fit["identified"]
    assert np.all(identified[1, :, :3] > identified[0, :, :3] - 0.5) and np.all(identified[1] < 100.0)
    row = prediction.row()
    assert row["fit_identified_regime_p_at_60s"] == row["fit_identified_regime_p_end"] == identified[1, 0, 0]
    assert np.isnan(row["fit_identified_regime_p_at_300s"])
    assert json.loads(json.dumps(prediction.summary()))["groups"] == list(GROUPS)


@pytest.mark.jsbsim
def test_the_surface_sensors_average_what_jsbsim_flew():
    flight = JSBSimFlight()
    fdm, total = flight.fdm, np.zeros(2)
    command = np.radians([4.0, 15.0])
    frames = 24
    for _ in range(frames):
        flight.step(surfaces_rad=command, duration_s=flight.dt)
        total += (fdm["fcs/aileron-pos-rad"], fdm["fcs/rudder-pos-rad"])
    # (one frame at a time, so the per-frame mean is the frame's own deflection; both from trim)
    trim = flight.trim_deflection_rad
    np.testing.assert_allclose(flight.mean_deflection_rad,
                               np.array([fdm["fcs/aileron-pos-rad"], fdm["fcs/rudder-pos-rad"]]) - trim)
    flight = JSBSimFlight()
    flight.step(surfaces_rad=command, duration_s=frames * flight.dt)
    np.testing.assert_allclose(flight.mean_deflection_rad, total / frames - trim, rtol=1e-12)
    # the F-16's rudder is rate limited (full travel in 0.4 s): a 15 deg step takes half of a 0.2 s
    # sample, so the sample's mean deflection is about three quarters of it; the aileron is not
    assert 0.72 * command[1] < flight.mean_deflection_rad[1] < 0.8 * command[1]
    np.testing.assert_allclose(flight.mean_deflection_rad[0], command[0], rtol=1e-9)


@pytest.mark.jsbsim
def test_on_jsbsim_the_trim_model_predicts_the_deflections_better_than_the_commands(truth):
    fit = {form: validation_set(Scenario().replace(estimator={"input": form})).score(truth.theta)["fit"]
           for form in ("deflection", "command")}
    other = GROUPS.index("other")
    # the rudder's rate limit lags a 3211's steps by up to a sample: a linear model in the command misses it
    assert fit["deflection"][other, 1] > fit["command"][other, 1] + 10.0
    assert np.all(fit["deflection"][:, :3] > fit["command"][:, :3])


def test_fly_prints_and_keeps_the_validation_fit(tmp_path, capsys):
    assert main(["fly", "--plant", "linear", "--duration", "30", "--out", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out
    assert "validation fit, %" in out and "identified at 20 s" in out and "best output-error, validation" in out
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["prediction"]["groups"] == list(GROUPS)
    assert (tmp_path / "f" / "prediction.png").stat().st_size > 20_000


def test_validate_scores_a_run_folder_and_a_truth_model_json(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["fly", "--plant", "linear", "--duration", "20", "--estimator", "wls", "--out", str(run)]) == 0
    assert main(["validate", "--model", str(run), "--out", str(tmp_path / "v")]) == 0
    out = capsys.readouterr().out
    assert "wls at 20 s on linear" in out and "trim model" in out and "best output-error, validation" in out
    scored = json.loads((tmp_path / "v" / "validation_fit.json").read_text())
    np.testing.assert_allclose(scored["fit_percent"]["trim model"], 100.0, atol=1e-6)   # the linear plant
    summary = json.loads((run / "summary.json").read_text())
    np.testing.assert_allclose(scored["fit_percent"]["wls at 20 s"], summary["prediction"]["fit_percent"]
                               ["identified"][-1], rtol=1e-9)                             # the same set and model
    assert main(["linearize", "--json", str(tmp_path / "fc2.json")]) == 0
    assert main(["validate", "--model", str(tmp_path / "fc2.json"), "--plant", "linear",
                 "--out", str(tmp_path / "w")]) == 0
    assert "fc2.json on linear" in capsys.readouterr().out
    assert main(["validate", "--model", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")]) == 2


def test_a_set_with_no_completed_flight_scores_nothing_and_says_why(truth):
    from dataclasses import replace

    from flightid.commands.fly import format_prediction
    from flightid.evidence.predictions import _scored

    flown = validation_set(LINEAR)
    failed = replace(flown, flights=tuple(replace(f, end_reason="left the envelope: altitude 494 m at t = 34.8 s")
                                          for f in flown.flights))
    assert failed.groups == ()
    scored = _scored(failed, np.stack([truth.theta, truth.theta]), failed.groups)
    assert scored["fit"].shape == scored["nrmse"].shape == (2, 0, 4)
    label = flown.flights[0].manoeuvre.label
    [line] = format_prediction({"groups": [], "incomplete": {label: failed.flights[0].end_reason}})
    assert "no validation flight completed" in line and label in line and "altitude 494 m" in line
