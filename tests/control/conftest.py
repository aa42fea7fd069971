"""An F-16-like lateral model for the controller tests.

Illustrative continuous stability derivatives of the order of a fighter near Mach 0.9 (roll
subsidence about -3 1/s, lightly damped Dutch roll about 4.6 rad/s, near-neutral spiral), not the
FC2 truth model. State (p, r, beta, phi) [rad/s, rad/s, rad, rad], inputs (aileron, rudder) [rad].
"""

import numpy as np
import pytest
import scipy.signal

from control_constants import DT, G_OVER_V, TAN_THETA


@pytest.fixture
def lateral_continuous():
    A = np.array(
        [
            [-3.0, 0.7, -30.0, 0.0],
            [-0.02, -0.45, 20.0, 0.0],
            [0.03, -1.0, -0.3, G_OVER_V],
            [1.0, TAN_THETA, 0.0, 0.0],
        ]
    )
    B = np.array([[-25.0, 5.0], [-1.0, -8.0], [0.0, 0.05], [0.0, 0.0]])
    return A, B


@pytest.fixture
def lateral_discrete(lateral_continuous):
    A, B = lateral_continuous
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), DT, method="zoh")
    return Ad, Bd
