"""The designed excitation's peaks: the F-16's as chosen on it, another aircraft's fitted to it."""

import math

import numpy as np
import pytest

from flightid.axes import LATERAL
from flightid.testbed.parts import (
    EXCITATION_RMS_RESPONSE,
    EXCITATION_TRAVEL_FRACTION,
    flown_excitation,
    truth_for,
    unit_excitation_response,
)
from flightid.testbed.scenario import Scenario


def test_the_f16_keeps_its_peaks_and_another_aircraft_leaves_them_to_be_fitted():
    f16 = Scenario()
    assert f16.excitation.amplitude_deg == LATERAL.excitation_peaks
    boeing = f16.replace(flight={"aircraft": "737"})
    assert boeing.excitation.amplitude_deg is None
    assert boeing.replace(flight={"aircraft": "f16"}).to_dict() == f16.to_dict()
    given = f16.replace(excitation={"amplitude_deg": (1.0, 2.0)}).replace(flight={"aircraft": "737"})
    assert given.excitation.amplitude_deg == (1.0, 2.0)                 # given, not a default: kept


@pytest.mark.jsbsim
def test_the_targets_are_what_the_f16s_peaks_ask_of_its_reference_model():
    f16 = Scenario()
    response = unit_excitation_response(f16, truth_for(f16))
    aileron, rudder = np.radians(f16.excitation.amplitude_deg)
    assert math.degrees(aileron * response[0, 0]) == pytest.approx(EXCITATION_RMS_RESPONSE["p"], rel=1e-3)
    assert math.degrees(rudder * response[1, 2]) == pytest.approx(EXCITATION_RMS_RESPONSE["beta"], rel=2e-3)


@pytest.mark.jsbsim
@pytest.mark.parametrize("aircraft", ["c172p", "737"])
def test_a_fitted_peak_asks_the_target_or_stops_at_half_the_travel(aircraft):
    scenario = Scenario().replace(flight={"aircraft": aircraft})
    truth = truth_for(scenario)
    peaks = np.radians(flown_excitation(scenario, truth).amplitude_deg)
    response = unit_excitation_response(scenario, truth)
    for j, state in enumerate(("p", "beta")):
        asked = math.degrees(peaks[j] * response[j, truth.state_names.index(state)])
        if peaks[j] == pytest.approx(truth.input_limits_rad[j] * EXCITATION_TRAVEL_FRACTION["lateral"], rel=1e-12):
            assert asked < EXCITATION_RMS_RESPONSE[state]
        else:
            assert asked == pytest.approx(EXCITATION_RMS_RESPONSE[state], rel=1e-12)
