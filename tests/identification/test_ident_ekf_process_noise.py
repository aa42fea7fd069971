"""The EKF measures its state process noise from its innovations (covariance matching).

On the exact linear model the innovations hold nothing beyond the filter's own prediction, so
every state's process noise falls to its floor; with a random disturbance of known variance on
one state the filter finds that variance there and nothing elsewhere. 300 s of the identification
tests' fighter model, 8 seeds; the bounds are three standard deviations of the running mean (an
exponential window of 250 updates averages about 500 squared innovations: a relative standard
deviation of sqrt(2 / 500), 6 %, of the innovation's variance, about 5 R on the disturbed state).
"""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import ParameterStructure
from flightid.identification.kalman import DEFAULT_PROCESS_NOISE_WINDOW, ExtendedKalman
from ident_model import SIGMA, discrete_model, inputs

SAMPLES = 1500


def adapted_process_noise(disturbance_std: np.ndarray, seed: int, **options) -> np.ndarray:
    """The filter's Q_x at the end, as multiples of each state's measurement noise variance, on
    x(k+1) = A x + B u + w, w ~ N(0, diag(disturbance_std^2)), y = x + eta."""
    theta = discrete_model()
    rng = np.random.default_rng(seed)
    u = inputs(SAMPLES)
    x = np.zeros((SAMPLES + 1, 4))
    for k in range(SAMPLES):
        x[k + 1] = theta[:, :4] @ x[k] + theta[:, 4:] @ u[k] + disturbance_std * rng.normal(size=4)
    y = x + SIGMA * rng.normal(size=x.shape)
    estimator = ExtendedKalman(structure=ParameterStructure.fc2(theta), noise_std=SIGMA, **options)
    estimate = estimator.initial(theta0=0.5 * theta)
    for k in range(SAMPLES):
        estimate = estimator.update(estimate, y=y[k], u=u[k], y_next=y[k + 1])
    return estimate.state["Q_x"] / SIGMA**2


@pytest.mark.parametrize("seed", range(8))
def test_the_process_noise_is_what_the_innovations_show(seed):
    assert DEFAULT_PROCESS_NOISE_WINDOW == 250
    exact = adapted_process_noise(np.zeros(4), seed)
    assert np.all(exact < 0.3)                       # from 1 (the start) towards the floor, 0.01
    disturbed = adapted_process_noise(np.array([2.0, 0.0, 0.0, 0.0]) * SIGMA, seed)
    assert 3.0 < disturbed[0] < 5.0                  # the disturbance's variance: 4 R on p
    assert np.all(disturbed[1:] < 0.3)


def test_the_bounds_hold_and_a_window_of_zero_keeps_it_fixed():
    bounded = adapted_process_noise(np.array([2.0, 0.0, 0.0, 0.0]) * SIGMA, 0, process_noise_bounds=(0.5, 2.0))
    np.testing.assert_allclose(bounded, [2.0, 0.5, 0.5, 0.5])
    theta = discrete_model()
    fixed = ExtendedKalman(structure=ParameterStructure.fc2(theta), noise_std=SIGMA, process_noise_window=0)
    estimate = fixed.update(fixed.initial(theta0=theta), y=np.zeros(4), u=np.ones(2), y_next=np.ones(4))
    assert "Q_x" not in estimate.state and fixed.options["process_noise_window"] == 0


def test_the_start_models_rows_can_start_with_more_process_noise_when_it_adapts():
    structure = ParameterStructure.fc2(discrete_model())          # rows p and beta identified
    np.testing.assert_allclose(ExtendedKalman(structure=structure, noise_std=SIGMA).state_process_std, SIGMA)
    more = {"start_model_rows_factor": 1.5}
    adapting = ExtendedKalman(structure=structure, noise_std=SIGMA, **more)
    np.testing.assert_allclose(adapting.state_process_std, SIGMA * np.array([1.0, 1.5, 1.0, 1.5]))
    for fixed in (ExtendedKalman(structure=structure, noise_std=SIGMA, process_noise_window=0, **more),
                  ExtendedKalman(structure=structure, noise_std=SIGMA, state_process_std=SIGMA, **more)):
        np.testing.assert_allclose(fixed.state_process_std, SIGMA)
    every_row = ParameterStructure.rows_unknown(discrete_model(), (0, 1, 2, 3))
    np.testing.assert_allclose(ExtendedKalman(structure=every_row, noise_std=SIGMA, **more).state_process_std, SIGMA)


@pytest.mark.parametrize("options, message", [
    ({"start_model_rows_factor": -1.0}, "`start_model_rows_factor` is -1.0"),
    ({"state_process_fraction": "x"}, "`state_process_fraction` is 'x'"),
    ({"process_noise_window": -1}, "`process_noise_window` is -1"),
    ({"process_noise_window": 2.5}, "`process_noise_window` is 2.5"),
    ({"process_noise_bounds": (2.0, 1.0)}, "`process_noise_bounds` is (2.0, 1.0)"),
    ({"process_noise_bounds": (0.0, np.inf)}, "`process_noise_bounds` is (0.0, inf)"),
])
def test_bad_adaptation_options_are_refused(options, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ExtendedKalman(structure=ParameterStructure.fc2(discrete_model()), noise_std=SIGMA, **options)
