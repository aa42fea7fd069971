"""The state filter of eq. (24) and the on-line noise estimate of MV."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import MinimumVariance, StateFilter

from conftest import SIGMA, noisy


def test_state_filter_on_true_matrices_beats_raw_measurements(theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    A, B = theta_true[:, :4], theta_true[:, 4:]
    filt = StateFilter(noise_std=SIGMA, process_noise_std=0.1 * SIGMA)
    state = filt.initial(x0=y[0])
    errors = []
    for k in range(1, 301):
        state = filt.update(state, A=A, B=B, u_previous=u[k - 1], y=y[k])
        errors.append(state.x - x[k])
        np.testing.assert_allclose(state.P, state.P.T, atol=1e-18)
    errors = np.array(errors[50:])
    # Filtered RMS error below the measurement noise on every state (bounded, Theorem 2).
    assert np.all(np.sqrt((errors**2).mean(axis=0)) < SIGMA)
    assert state.updates == 300


def test_state_filter_skips_nan_measurement(theta_true):
    A, B = theta_true[:, :4], theta_true[:, 4:]
    filt = StateFilter(noise_std=SIGMA)
    s0 = filt.initial(x0=np.ones(4))
    s1 = filt.update(s0, A=A, B=B, u_previous=np.zeros(2), y=np.full(4, np.nan))
    np.testing.assert_allclose(s1.x, A @ np.ones(4))               # predict only
    assert s1.skipped == 1 and s1.updates == 0
    assert np.trace(s1.P) > 0
    with pytest.raises(InputError, match=r"`A` \(4, 3\).*Expected \(4, 4\)"):
        filt.update(s0, A=np.zeros((4, 3)), B=B, u_previous=np.zeros(2), y=np.zeros(4))


def test_mv_estimates_noise_online(fc2, theta_true):
    from conftest import simulate
    x, u = simulate(theta_true, 3000)
    y = noisy(x, SIGMA, 1, seed=8)[0]
    # Start the noise guess 50 % high; the estimate must come within 15 % of the truth
    # (about 1500 residuals per row: the sampling error of a variance is ~ sqrt(2/1500) = 4 %).
    mv = MinimumVariance(structure=fc2, noise_std=1.5 * SIGMA, estimate_noise=True)
    est = mv.initial(theta0=0.5 * theta_true)
    for k in range(0, 3000, 2):
        est = mv.update(est, y=y[k], u=u[k], y_next=y[k + 1])
    sigma_hat = est.diagnostics["noise_std"]
    np.testing.assert_allclose(sigma_hat, SIGMA, rtol=0.15)
    assert mv.options["estimate_noise"] is True
    # And the parameters still converge (a single run at nominal noise: a13 and b12 scatter
    # by tens of percent, so the bound is 40 % of the initial error).
    q = fc2.unknowns(theta_true)
    assert np.linalg.norm(est.q - q) < 0.4 * np.linalg.norm(0.5 * q)
