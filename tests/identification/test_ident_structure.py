"""ParameterStructure: names, conversions, presets, shape errors."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import ParameterStructure


def test_fc2_names_and_sizes(fc2):
    assert fc2.n_states == 4 and fc2.n_inputs == 2 and fc2.n_unknowns == 12
    assert fc2.names == ("a11", "a12", "a13", "a14", "b11", "b12",
                         "a31", "a32", "a33", "a34", "b31", "b32")
    assert fc2.state_names == ("p", "r", "beta", "phi")
    assert fc2.input_names == ("aileron", "rudder")


def test_round_trip_and_split(fc2, theta_true):
    q = fc2.unknowns(theta_true)
    np.testing.assert_array_equal(q, theta_true[[0, 0, 0, 0, 0, 0, 2, 2, 2, 2, 2, 2],
                                                [0, 1, 2, 3, 4, 5, 0, 1, 2, 3, 4, 5]])
    np.testing.assert_array_equal(fc2.theta_from(q), theta_true)
    A, B = fc2.split(theta_true)
    np.testing.assert_array_equal(np.hstack([A, B]), theta_true)
    # Known entries come from the structure, never from q.
    theta = fc2.theta_from(np.zeros(12))
    np.testing.assert_array_equal(theta[[1, 3]], theta_true[[1, 3]])
    np.testing.assert_array_equal(theta[[0, 2]], 0.0)


def test_unknown_values_in_theta_are_ignored(theta_true):
    mask = np.zeros((4, 6), bool)
    mask[0, 2] = True
    theta = theta_true.copy()
    theta[0, 2] = np.nan                       # the unknown entry's value does not matter
    s = ParameterStructure(mask=mask, theta=theta)
    assert s.names == ("a13",)
    assert s.theta_from([7.0])[0, 2] == 7.0


@pytest.mark.parametrize("call, name", [
    (lambda s: s.unknowns(np.zeros((4, 5))), "theta"),
    (lambda s: s.theta_from(np.zeros(11)), "q"),
    (lambda s: ParameterStructure(mask=np.ones((4, 6), bool), theta=np.zeros((3, 6))), "theta"),
])
def test_shape_errors_name_the_argument(fc2, call, name):
    expected = rf"Dimensions of `{name}` \([0-9, ]+\) are inconsistent\. Expected \([0-9, ]+\)\."
    with pytest.raises(InputError, match=expected):
        call(fc2)
