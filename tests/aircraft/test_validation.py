"""The linear truth model agrees with nonlinear JSBSim for small inputs and drifts for large."""

import numpy as np
import pytest

from flightid.aircraft import build_truth_model
from flightid.aircraft.flight import JSBSimFlight
from flightid.aircraft.validation import doublet, validate_truth_model

pytestmark = pytest.mark.jsbsim


def test_doublet_shape():
    u = doublet(amplitude_rad=1.0, dt=0.2, duration_s=4.0, start_s=1.0, half_width_s=1.0)
    np.testing.assert_array_equal(u, [0] * 5 + [1] * 5 + [-1] * 5 + [0] * 5)


def test_small_doublets_agree_and_large_ones_drift():
    cases = validate_truth_model(build_truth_model(), amplitudes_deg=(1.0, 15.0), duration_s=8.0)
    by_key = {(c.surface, c.amplitude_deg): c for c in cases}
    for surface in ("aileron", "rudder"):
        small, large = by_key[(surface, 1.0)], by_key[(surface, 15.0)]
        assert np.all(small.nrmse < 0.1), (surface, small.nrmse)
        assert np.max(large.nrmse) > 2 * np.max(small.nrmse)


def test_held_rudder_stays_deflected_on_the_bare_airframe():
    # The shipped yaw loop washes a held rudder out; the bare airframe must not.
    flight = JSBSimFlight(hold=None)
    flight.step(surfaces_rad=np.array([0.0, np.radians(2.0)]), duration_s=1.0)
    # (commands are from the trim deflection, 1e-5 rad on the F-16)
    assert flight.state().rudder_rad == pytest.approx(flight.trim_deflection_rad[1] + np.radians(2.0), rel=1e-9)
    assert flight.mean_deflection_rad[1] > 0.5 * np.radians(2.0)


def test_longitudinal_hold_keeps_altitude_and_mach_in_bank():
    flight = JSBSimFlight()
    for k in range(300):  # 60 s of a 5 deg aileron square wave with a weak bank feedback
        square = np.radians(5.0) * np.sign(np.cos(2 * np.pi * 0.4 * k * 0.2))
        flight.step(surfaces_rad=np.array([square - 0.12 * flight.model_state()[3], 0.0]), duration_s=0.2)
        state = flight.state()
        assert abs(state.altitude_m - 3000.0) < 15.0
        assert abs(state.mach - 0.9) < 0.02


def test_hold_runs_inside_jsbsim_only_when_engaged():
    held, free = JSBSimFlight(), JSBSimFlight(hold=None)
    assert held.fdm["flightid/hold/engaged"] == 1.0 and free.fdm["flightid/hold/engaged"] == 0.0
    elevator, throttle = free.fdm["fcs/elevator-cmd-norm"], free.fdm["fcs/throttle-cmd-norm"]
    for flight in (held, free):
        flight.step(surfaces_rad=np.array([np.radians(5.0), 0.0]), duration_s=4.0)
    # Without the hold the pilot's longitudinal commands stay at trim; with it they move.
    assert (free.fdm["fcs/elevator-cmd-norm"], free.fdm["fcs/throttle-cmd-norm"]) == (elevator, throttle)
    assert held.fdm["fcs/elevator-cmd-norm"] != elevator


def test_the_hold_is_fitted_to_the_aircraft_and_the_f16_keeps_its_own():
    from flightid.aircraft.catalogue import default_condition
    from flightid.aircraft.flight import (
        HOLD_GAIN_FACTORS,
        THROTTLE_GAIN_FACTORS,
        LongitudinalHold,
        altitude_loop_damping,
        throttle_effect,
    )

    for kept in ("f16", "OV10"):            # tuned on the F-16; the OV10 has no longitudinal model (its elevator)
        assert LongitudinalHold.fitted(condition=default_condition(kept), aircraft=kept, airframe="bare") \
            == LongitudinalHold()
    condition = default_condition("A320")
    fitted = LongitudinalHold.fitted(condition=condition, aircraft="A320", airframe="bare")
    model = build_truth_model(condition=condition, aircraft="A320", axis="longitudinal")
    effect = throttle_effect(condition=condition, aircraft="A320", airframe="bare")
    assert effect > 0                                                     # more throttle, faster
    factor, throttle = fitted.k_altitude / LongitudinalHold().k_altitude, fitted.k_mach / LongitudinalHold().k_mach
    assert min(abs(factor - f) for f in HOLD_GAIN_FACTORS) < 1e-12 and factor > 1
    assert min(abs(throttle - f) for f in THROTTLE_GAIN_FACTORS) < 1e-12
    # The F-16's gains close a diverging loop on the A320; the fitted ones the best damped of the pairs.
    damping = altitude_loop_damping(model, fitted, throttle_effect=effect)
    assert altitude_loop_damping(model, LongitudinalHold(), throttle_effect=effect) < 0 < damping
    assert all(altitude_loop_damping(model, LongitudinalHold().scaled(f, throttle=t), throttle_effect=effect) <= damping
               for f in HOLD_GAIN_FACTORS for t in THROTTLE_GAIN_FACTORS)


def test_the_fitted_throttle_holds_the_pa28s_speed():
    # With the F-16's throttle gains the pa28's speed and altitude swung in a growing 70 s
    # oscillation, 12 % of its speed and 20 m by 300 s: its throttle accelerates it a fifteenth
    # as fast as the F-16's. The fit raises the throttle's gains, which damp the design model
    # better than any elevator gains alone.
    from flightid.aircraft.catalogue import default_condition
    from flightid.aircraft.flight import HOLD_GAIN_FACTORS, LongitudinalHold, altitude_loop_damping, throttle_effect

    condition = default_condition("pa28")
    effect = throttle_effect(condition=condition, aircraft="pa28", airframe="bare")
    assert 0 < effect < throttle_effect(condition=default_condition("f16"), aircraft="f16", airframe="bare") / 5
    model = build_truth_model(condition=condition, aircraft="pa28", axis="longitudinal")
    fitted = LongitudinalHold.fitted(condition=condition, aircraft="pa28", airframe="bare")
    assert fitted.k_mach > LongitudinalHold().k_mach
    assert max(altitude_loop_damping(model, LongitudinalHold().scaled(f), throttle_effect=effect)
               for f in HOLD_GAIN_FACTORS) < altitude_loop_damping(model, fitted, throttle_effect=effect)

    completed, altitude_off, mach_off = flown_off_trim("pa28", duration_s=300.0)
    assert completed and max(mach_off) / condition.mach < 0.02 and max(altitude_off) < 5.0


def flown_off_trim(aircraft: str, *, duration_s: float) -> tuple[bool, list[float], list[float]]:
    """A closed-loop flight of the default scenario: whether it completed, and how far its altitude
    (m) and Mach number stood from the trim condition at each sample."""
    from flightid.testbed.loop import ClosedLoop
    from flightid.testbed.scenario import Scenario

    loop = ClosedLoop(Scenario().replace(flight={"aircraft": aircraft, "duration_s": duration_s}))
    flight, condition = loop.plant.flight, loop.plant.truth.condition
    altitude_off, mach_off = [], []

    class OffTrim:
        def on_sample(self, record):
            state = flight.state()
            altitude_off.append(abs(state.altitude_m - condition.altitude_m))
            mach_off.append(abs(state.mach - condition.mach))

        def on_event(self, event):
            pass

    return loop.run(observers=(OffTrim(),)).completed, altitude_off, mach_off


def test_the_fitted_hold_keeps_the_a320_at_its_trim_in_the_closed_loop():
    # With the F-16's gains this flight's altitude swings 39 m off by 125 s, and growing.
    completed, altitude_off, mach_off = flown_off_trim("A320", duration_s=150.0)
    assert completed and max(altitude_off) < 15.0 and max(mach_off) < 0.01


def test_the_mach_hold_drives_every_engine_of_a_twin_alike():
    # Driving the first engine alone, 60 s of this loop left the 737's throttles at 0.86 and 0.72:
    # a thrust difference that yaws the aircraft whose lateral dynamics are being identified.
    from flightid.testbed.loop import ClosedLoop
    from flightid.testbed.scenario import Scenario

    loop = ClosedLoop(Scenario().replace(flight={"aircraft": "737", "duration_s": 30.0}))
    fdm = loop.plant.flight.fdm
    trim = fdm["fcs/throttle-cmd-norm[1]"]
    assert loop.run().completed
    first, second = fdm["fcs/throttle-cmd-norm[0]"], fdm["fcs/throttle-cmd-norm[1]"]
    assert abs(first - trim) > 0.01                                     # the hold moved the throttle
    assert first == second
