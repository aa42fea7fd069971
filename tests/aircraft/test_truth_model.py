"""The FC2 truth model: trim, linearisation, discretisation, file format, physics."""

import json

import numpy as np
import pytest
import scipy.signal

from flightid.aircraft import FC2, FlightCondition, TruthModel, build_truth_model, discretize, load_aircraft
from flightid.aircraft.trim import trim
from flightid.errors import InputError, TrimError

pytestmark = pytest.mark.jsbsim


@pytest.fixture(scope="module")
def truth():
    return build_truth_model()


def test_trim_reaches_fc2_wings_level_with_gear_up():
    fdm = load_aircraft("f16", "bare")
    point = trim(fdm, FC2)
    assert point.mach == pytest.approx(0.9, abs=1e-4)
    assert point.altitude_m == pytest.approx(3000.0, abs=0.5)
    assert abs(np.degrees(point.phi_rad)) < 0.5
    assert abs(point.beta_rad) < 1e-3
    assert fdm["gear/gear-pos-norm"] == 0.0
    assert 0.0 < point.throttle < 1.0
    assert fdm["simulation/dt"] == pytest.approx(1 / 120)


def test_names_shapes_and_time_step_restored(truth):
    assert truth.state_names == ("p", "r", "beta", "phi")
    assert truth.input_names == ("aileron", "rudder")
    assert truth.state_units == ("rad/s", "rad/s", "rad", "rad")
    assert truth.A.shape == (4, 4) and truth.B.shape == (4, 2)
    assert truth.A_continuous.shape == (4, 4) and truth.B_continuous.shape == (4, 2)
    assert truth.dt == 0.2
    assert truth.theta.shape == (4, 6)


def test_bare_f16_lateral_physics_at_fc2(truth):
    modes = truth.modes()
    roll, spiral, dutch_roll = modes["roll"], modes["spiral"], modes["dutch_roll"]
    # A lightly damped Dutch roll near 5 rad/s.
    assert 4.0 < dutch_roll.frequency_rad_s < 6.5
    assert 0.0 < dutch_roll.damping < 0.3
    # Roll subsidence faster than 1 s; a slow spiral (stable or slowly divergent).
    assert roll.stable and roll.time_constant_s < 1.0
    assert abs(spiral.eigenvalue.real) < 0.05
    # phi is the kinematic integral of p (body axes, tan(theta) r term small at trim).
    assert truth.A_continuous[3, 0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(truth.B_continuous[3] == 0.0)
    # Aileron rolls right; rudder yaws left (trailing edge left, positive deflection).
    assert truth.B_continuous[0, 0] > 0 and truth.B_continuous[1, 1] < 0


def test_augmented_airframe_differs_from_bare(truth):
    augmented = build_truth_model(airframe="augmented")
    assert augmented.airframe == "augmented"
    # The shipped roll-rate loop makes roll damping (A[p, p]) much stronger.
    assert not np.allclose(augmented.A_continuous, truth.A_continuous, atol=1e-3)


def test_discretisation_matches_scipy_cont2discrete(truth):
    Ad, Bd, *_ = scipy.signal.cont2discrete(
        (truth.A_continuous, truth.B_continuous, np.eye(4), np.zeros((4, 2))), 0.2, method="zoh")
    np.testing.assert_allclose(truth.A, Ad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(truth.B, Bd, rtol=0, atol=1e-12)
    A, B = discretize(truth.A_continuous, truth.B_continuous, 0.05)
    np.testing.assert_allclose(truth.with_dt(0.05).A, A, atol=0)


def test_json_round_trip(truth, tmp_path):
    path = truth.save(tmp_path / "fc2.json")
    data = json.loads(path.read_text())
    for key in ("A", "B", "A_continuous", "B_continuous", "dt", "states", "inputs", "units", "condition", "trim"):
        assert key in data
    assert isinstance(data["A"], list) and len(data["A"]) == 4 and len(data["A"][0]) == 4
    loaded = TruthModel.load(path)
    np.testing.assert_array_equal(loaded.A, truth.A)
    np.testing.assert_array_equal(loaded.B_continuous, truth.B_continuous)
    assert loaded.condition == truth.condition and loaded.trim == truth.trim
    assert loaded.to_statespace().dt == 0.2


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.pop("A"), "missing key 'A'"),
        (lambda d: d.update(B=[[1, 2]]), "key 'B' has shape (1, 2); expected (4, 2)"),
        (lambda d: d.update(dt=-1), "key 'dt'"),
        (lambda d: d.update(version=99), "key 'version'"),
        (lambda d: d.update(A=[["x"] * 4] * 4), "key 'A' is not a matrix of numbers"),
    ],
)
def test_malformed_truth_model_file_names_the_problem(truth, tmp_path, edit, message):
    data = truth.to_dict()
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as error:
        TruthModel.load(path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_invalid_json_reports_line_and_column(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "A": [1, 2,,]\n}')
    with pytest.raises(InputError, match=r"line 2, column"):
        TruthModel.load(path)


def test_untrimmable_condition_raises_trim_error():
    with pytest.raises(TrimError, match="Mach 0.9, 25000 m"):
        build_truth_model(condition=FlightCondition(mach=0.9, altitude_m=25000.0))


@pytest.mark.parametrize("kwargs", [dict(mach=0.9, altitude_m=-10.0), dict(mach=0.0, altitude_m=3000.0)])
def test_invalid_flight_condition(kwargs):
    with pytest.raises(InputError, match="flight condition"):
        FlightCondition(**kwargs)


def test_unknown_aircraft_and_airframe():
    with pytest.raises(InputError, match="unknown aircraft 'c172'"):
        build_truth_model(aircraft="c172")
    with pytest.raises(InputError, match="unknown airframe"):
        load_aircraft("f16", "rigid")
