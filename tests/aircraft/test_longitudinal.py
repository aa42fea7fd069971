"""The longitudinal axis: its truth model, its flight with the lateral axis held, and the loop on it."""

import json
import math

import numpy as np
import pytest

from flightid.aircraft.catalogue import default_condition
from flightid.aircraft.finite_difference import (
    check_linearisation,
)
from flightid.aircraft.flight import JSBSimFlight
from flightid.aircraft.truth_model import build_truth_model
from flightid.axes import LONGITUDINAL, axis_named
from flightid.cli import main
from flightid.errors import InputError
from flightid.modes import longitudinal_modes
from flightid.testbed.scenario import Scenario


@pytest.fixture(scope="module")
def boeing():
    return build_truth_model(condition=default_condition("737"), aircraft="737", axis="longitudinal")


def test_the_737_longitudinal_model_has_its_states_modes_and_throttle_travel(boeing):
    assert (boeing.axis, boeing.state_names, boeing.input_names) == ("longitudinal", LONGITUDINAL.states,
                                                                    LONGITUDINAL.inputs)
    assert np.all(boeing.B_continuous[3] == 0)                    # the pitch is kinematic
    modes = boeing.modes()
    assert set(modes) == {"short_period", "phugoid"}
    assert modes["short_period"].frequency_rad_s > 10 * modes["phugoid"].frequency_rad_s
    assert modes["short_period"].stable and modes["phugoid"].stable
    assert boeing.B_continuous[2, 0] < 0                           # trailing edge down pitches the nose down


def test_the_central_differences_agree_with_jsbsims_linearisation_on_the_737(boeing):
    check = check_linearisation(boeing)
    assert check.A_difference < 1e-3 and check.B_difference < 1e-3
    assert check.identified_rows == ("alpha", "q") and check.identified_rows_difference < 1e-3
    assert str(check).startswith("checked against JSBSim's linearisation")     # what flightid linearize prints


@pytest.mark.parametrize("aircraft", ["f16", "c172p", "A4"])
def test_the_short_period_rows_settle_the_alpha_dot_loop_and_agree_with_jsbsims_linearisation(aircraft):
    # JSBSim's angle-of-attack rate lags one evaluation: read after a single run_ic, the F-16's
    # alpha-alpha entry was 7 % off (-1.682 against -1.567 1/s) and the c172p's elevator column 2 %.
    truth = build_truth_model(condition=default_condition(aircraft), aircraft=aircraft, axis="longitudinal")
    check = check_linearisation(truth)
    assert check.identified_rows == ("alpha", "q") and check.identified_rows_difference < 1e-3


def test_the_longitudinal_model_file_round_trips_its_axis(boeing, tmp_path):
    loaded = type(boeing).load(boeing.save(tmp_path / "model.json"))
    assert loaded.axis == "longitudinal" and loaded.state_names == boeing.state_names
    assert np.array_equal(loaded.A, boeing.A)


def test_a_longitudinal_flight_holds_the_wings_level_and_flies_its_elevator(boeing):
    flight = JSBSimFlight(condition=boeing.condition, aircraft="737", axis="longitudinal")
    assert np.allclose(flight.model_state(), 0.0, atol=1e-6)
    bank0 = flight.fdm["attitude/phi-rad"]
    for k in range(50):                                            # 10 s of 2 deg elevator doublets
        flight.step(surfaces_rad=np.array([math.radians(2.0) * (1 if (k // 5) % 2 else -1)]), duration_s=0.2)
        assert abs(flight.fdm["attitude/phi-rad"] - bank0) < math.radians(0.5)
        assert abs(flight.fdm["aero/beta-rad"]) < math.radians(0.5)
    assert flight.mean_deflection_rad[0] == pytest.approx(math.radians(2.0) * (1 if (49 // 5) % 2 else -1))
    assert np.max(np.abs(flight.model_state()[2])) > math.radians(0.5)   # it pitched


def test_longitudinal_modes_name_a_real_short_period_pair_fast_and_slow():
    A = np.diag([-3.0, -1.0, 0.0, 0.0])
    A[2:, 2:] = [[-0.01, 0.05], [-0.05, -0.01]]
    modes = longitudinal_modes(A)
    assert set(modes) == {"short_period_fast", "short_period_slow", "phugoid"}
    assert modes["short_period_fast"].time_constant_s == pytest.approx(1 / 3)
    assert modes["phugoid"].damping == pytest.approx(0.01 / math.hypot(0.01, 0.05))


def test_a_scenario_takes_the_axis_defaults_and_changes_them_with_the_axis():
    lateral = Scenario()
    longitudinal = lateral.replace(flight={"axis": "longitudinal"})
    assert longitudinal.estimator.rows == LONGITUDINAL.identified_rows
    assert longitudinal.noise.std == LONGITUDINAL.noise_std
    assert longitudinal.excitation.amplitude_deg is None            # fitted to the aircraft when flown
    assert longitudinal.timing.adaptation_start_s == LONGITUDINAL.adaptation_start_s > 0
    assert longitudinal.replace(flight={"axis": "lateral"}).to_dict() == lateral.to_dict()
    kept = lateral.replace(estimator={"rows": ("p",)}).replace(flight={"axis": "longitudinal"})
    assert kept.estimator.rows == ("p",)                           # given, not a default: kept (and refused later)
    assert longitudinal.noise_std_si[0] == LONGITUDINAL.noise_std[0]          # m/s stays m/s
    assert longitudinal.noise_std_si[1] == pytest.approx(math.radians(LONGITUDINAL.noise_std[1]))
    with pytest.raises(InputError, match="flight.axis = 'vertical'"):
        lateral.replace(flight={"axis": "vertical"})
    with pytest.raises(InputError, match="unknown axis"):
        axis_named("vertical")


def test_fly_the_737_on_the_longitudinal_axis_writes_its_states_and_tracks_the_pitch_rate(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fly", "--aircraft", "737", "--axis", "longitudinal", "--duration", "20", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "longitudinal axis" in printed and "(V m/s; alpha deg; q deg/s; theta deg)" in printed
    assert "pitch-rate tracking after 15 s" in printed and "deg (elevator)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["axis"] == "longitudinal" and summary["tracking"]["state"] == "q"
    assert summary["completed"]
    assert summary["parameters"]["names"][0] == "a21"              # the alpha row is the first identified
    assert (out / "pitch_rate.png").is_file() and not (out / "roll_rate.png").exists()
    header = (out / "history.csv").open().readline()
    assert "true_alpha" in header and "control_elevator" in header and "throttle" not in header


def test_a_lateral_fault_on_a_longitudinal_flight_is_one_line(tmp_path, capsys):
    assert main(["fly", "--aircraft", "737", "--axis", "longitudinal", "--plant", "linear", "--duration", "5",
                 "--fault", "aileron_effectiveness=0.5,aileron_loss_time_s=2", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a flight on the lateral axis" in err, err


def test_linearize_and_validate_take_the_longitudinal_axis(tmp_path, capsys):
    assert main(["linearize", "--aircraft", "c172p", "--axis", "longitudinal"]) == 0
    printed = capsys.readouterr().out
    assert "longitudinal modes:" in printed and "short period" in printed and "phugoid" in printed
    assert "checked against JSBSim's linearisation" in printed
    out = tmp_path / "validate"
    assert main(["validate", "--aircraft", "c172p", "--axis", "longitudinal", "--excitation-scales", "none",
                 "--duration", "6", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    rows = [line.split() for line in printed.splitlines() if line.strip().startswith("elevator")]
    assert [row[1] for row in rows] == ["0.5°", "2°", "5°"]
    assert all(float(row[3]) < 0.1 and float(row[4]) < 0.1 for row in rows)     # alpha and q within 10 %
    assert json.loads((out / "truth_model.json").read_text())["axis"] == "longitudinal"
