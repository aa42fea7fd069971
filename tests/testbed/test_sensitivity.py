"""The sensitive parameters: the ones a flight of the aircraft determines, found from its bound."""

import numpy as np
import pytest

from flightid.testbed.scenario import Scenario
from flightid.testbed.sensitivity import SENSITIVE_FACTOR, determined, sensitive_parameters


def test_determined_keeps_the_bounds_within_the_factor_of_the_median():
    relative = np.array([0.01, 0.02, 0.02, 0.02 * SENSITIVE_FACTOR, 0.02 * SENSITIVE_FACTOR * 1.01, np.inf])
    np.testing.assert_array_equal(determined(relative), [True, True, True, True, False, False])
    # The rule does not move when every bound shrinks alike (a longer flight).
    np.testing.assert_array_equal(determined(relative / 7), determined(relative))
    assert not determined(np.array([np.inf, np.inf])).any()


@pytest.mark.jsbsim
def test_at_fc2_the_flight_determines_the_eight_of_the_papers_experiment():
    assert sensitive_parameters(Scenario()) == ("a11", "a12", "a13", "b11", "b12", "a32", "a33", "b32")
    # The case decides, not the run: the excitation flown, the seed and the plant do not move it.
    assert sensitive_parameters(Scenario().replace(flight={"seed": 3, "duration_s": 300.0},
                                                   excitation={"kind": "none"})) == sensitive_parameters(Scenario())


@pytest.mark.jsbsim
def test_on_the_737_the_rudders_roll_effect_is_not_determined():
    # Its bound on the 737's default flight is about 3 times the median relative bound (39 % of its value).
    names = sensitive_parameters(Scenario().replace(flight={"aircraft": "737"}))
    assert "b12" not in names and {"a11", "b11", "a32", "a33", "b32"} <= set(names)
