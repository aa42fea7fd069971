"""Any model of the jsbsim wheel: names, default conditions, surfaces, the bare airframe, the
central-difference check of the truth model."""

import math

import numpy as np
import pytest

from flightid.aircraft import FC2, build_truth_model
from flightid.aircraft.catalogue import (
    ENGINE_CONDITIONS,
    check_aircraft_name,
    default_condition,
    engine_kind,
    wheel_aircraft,
)
from flightid.aircraft.finite_difference import check_linearisation, largest_relative_difference
from flightid.aircraft.flight import JSBSimFlight
from flightid.aircraft.jsbsim_model import aircraft_spec
from flightid.cli import main
from flightid.errors import InputError

pytestmark = pytest.mark.jsbsim


def test_the_wheel_ships_the_models_the_testbed_flies():
    names = wheel_aircraft()
    assert {"f16", "737", "global5000", "T37", "c172p"} <= set(names)
    assert names == tuple(sorted(names))
    with pytest.raises(InputError, match=r"unknown aircraft 'c172'; expected a model of the jsbsim wheel: 737, "):
        check_aircraft_name("c172")


def test_default_conditions_come_from_the_aircraft_or_its_engines():
    assert (default_condition("f16").mach, default_condition("f16").altitude_m) == (FC2.mach, FC2.altitude_m)
    assert default_condition("f16").name == "FC2"
    assert engine_kind("c172p") == "piston" and engine_kind("737") == "turbine"
    assert (default_condition("c172p").mach, default_condition("c172p").altitude_m) == ENGINE_CONDITIONS["piston"]


def test_surfaces_and_travel_are_read_from_the_aircraft_file():
    f16 = aircraft_spec("f16")
    assert f16.limits_rad == (0.375, 0.524)
    assert f16.command_scales_rad == ((0.375, 0.375), (0.524, 0.524))
    shipped = aircraft_spec("c172p", "augmented")
    # Its aileron scale: -20 to 15 deg at 0.01745 rad/deg; the aerodynamics read the left aileron.
    assert shipped.surface_positions == ("fcs/left-aileron-pos-rad", "fcs/rudder-pos-rad")
    assert shipped.command_scales_rad[0] == pytest.approx((20 * 0.01745, 15 * 0.01745), rel=1e-12)
    assert shipped.scales_at([0.1, 0.0]) == pytest.approx((15 * 0.01745, 16 * 0.01745), rel=1e-12)
    assert shipped.scales_at([-0.1, 0.0])[0] == pytest.approx(20 * 0.01745, rel=1e-12)
    # The bare airframe moves it the smaller travel either way: no kink at zero.
    bare = aircraft_spec("c172p")
    assert bare.command_scales_rad[0] == pytest.approx((15 * 0.01745, 15 * 0.01745), rel=1e-12)
    assert bare.limits_rad[0] == shipped.limits_rad[0]


def test_a_model_whose_aerodynamics_read_no_deflection_in_radians_is_refused_in_one_line(capsys):
    with pytest.raises(InputError, match=r"'T38'.*fcs/left-aileron-pos-norm; expected a deflection in radians"):
        aircraft_spec("T38")
    assert main(["linearize", "--aircraft", "T38"]) == 2
    err = capsys.readouterr().err.strip()
    assert "T38" in err and len(err.splitlines()) == 1


def test_the_bare_airframe_flies_each_surface_as_commanded_where_the_shipped_one_damps_the_rudder():
    condition = default_condition("737")
    deflections = {}
    for airframe in ("bare", "augmented"):
        flight = JSBSimFlight(condition=condition, aircraft="737", airframe=airframe)
        flown = []
        for _ in range(10):
            flight.step(surfaces_rad=np.array([0.02, 0.03]), duration_s=0.2)
            flown.append(flight.mean_deflection_rad.copy())
        deflections[airframe] = np.array(flown)
    np.testing.assert_allclose(deflections["bare"], np.tile([0.02, 0.03], (10, 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(deflections["augmented"][:, 0], 0.02, rtol=0, atol=1e-12)
    # The shipped 737's yaw damper moves the rudder off its command as the aircraft yaws.
    assert np.max(np.abs(deflections["augmented"][:, 1] - 0.03)) > 1e-3


@pytest.mark.parametrize("aircraft", ["f16", "737", "c172p", "A320"])
def test_the_truth_model_agrees_with_central_differences_of_the_aircraft(aircraft):
    truth = build_truth_model(condition=default_condition(aircraft), aircraft=aircraft)
    check = check_linearisation(truth)
    assert check.A_difference < 1e-3 and check.B_difference < 1e-3


def test_the_relative_difference_ignores_negligible_entries_only():
    reference = np.array([[1.0, 1e-4], [2.0, -3.0]])
    assert largest_relative_difference(reference + [[0, 1e-4], [0, 0]], reference) == 0.0
    assert largest_relative_difference(reference + [[0, 0], [0, 0.03]], reference) == pytest.approx(0.01)


def test_fly_and_linearize_take_any_aircraft_at_its_own_condition(tmp_path, capsys):
    assert main(["linearize", "--aircraft", "c172p"]) == 0
    out = capsys.readouterr().out
    assert "c172p (bare airframe) trimmed at Mach 0.15, 1000 m" in out
    assert "largest relative difference" in out
    run = tmp_path / "run"
    assert main(["fly", "--aircraft", "737", "--duration", "20", "--out", str(run)]) == 0
    out = capsys.readouterr().out
    assert "737 bare airframe at Mach 0.7, 7000 m" in out
    assert math.isfinite(float(out.split("ratio ")[1].split()[0]))


def test_the_aircraft_table_says_how_far_each_model_got(tmp_path, capsys):
    table = tmp_path / "aircraft.md"
    assert main(["aircraft", "--aircraft", "737,T38", "--no-flight", "--out", str(table)]) == 0
    rows = {line.split(" | ")[0].strip("| "): line for line in table.read_text().splitlines()[2:]}
    assert set(rows) == {"737", "T38"}
    assert "| Mach 0.7, 7000 m | yes |" in rows["737"]
    check = rows["737"].split(" | ")[5]                    # A, B; the identified rows, each < 1e-3
    assert all(float(figure) < 1e-3 for figure in check.replace(";", ",").split(", ")), check
    assert "no (surfaces: aircraft 'T38'" in rows["T38"]
    assert main(["aircraft", "--aircraft", "c172"]) == 2
    assert "--aircraft: unknown aircraft 'c172'" in capsys.readouterr().err


def test_the_closed_loop_study_across_aircraft_writes_one_study_each_and_a_table(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["study", "--closed-loop", "--aircraft", "737,c172p", "--runs", "1", "--duration", "20",
                 "--plants", "jsbsim", "--excitations", "multisine", "--estimator", "ekf", "--out", str(out)]) == 0
    assert (out / "737" / "results.csv").is_file() and (out / "c172p" / "closed_loop.md").is_file()
    table = (out / "aircraft.md").read_text()
    assert "| 737 | Mach 0.7, 7000 m | ekf | 1 (1) | a11 a12 a13 b11 a32 a33 b32 |" in table
    assert "| c172p | Mach 0.15, 1000 m | ekf | 1 (1) |" in table
    capsys.readouterr()
    assert main(["study", "--closed-loop", "--aircraft", "737,c172p", "--runs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("several aircraft need --out, the folder their studies go in") and len(err.splitlines()) == 1


def test_a_propeller_aircraft_holds_its_trim_deflections():
    # Its torque asks for aileron and rudder at trim; commands are perturbations from them.
    flight = JSBSimFlight(condition=default_condition("pa28"), aircraft="pa28")
    assert np.all(np.abs(flight.trim_deflection_rad) > 1e-3)
    for _ in range(150):
        flight.step(surfaces_rad=np.zeros(2), duration_s=0.2)
    np.testing.assert_allclose(flight.mean_deflection_rad, 0.0, atol=1e-12)
    assert np.max(np.abs(np.degrees(flight.model_state()))) < 0.05      # 30 s later, still in trim


def test_a_model_that_reads_flightgears_properties_is_trimmed_and_flies():
    # fokker100 reads properties FlightGear would make (a pushback, weight on wheels): each is made
    # on demand, and the time that JSBSim's interrupted initial run suspended is resumed.
    flight = JSBSimFlight(condition=default_condition("fokker100"), aircraft="fokker100")
    flight.step(surfaces_rad=np.array([0.05, 0.0]), duration_s=1.0)
    assert flight.time_s == pytest.approx(1.0) and flight.fdm.get_sim_time() == pytest.approx(1.0)
    assert np.degrees(flight.model_state()[0]) > 1.0             # it rolls
