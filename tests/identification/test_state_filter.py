"""The state filter of eq. (24)."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import StateFilter

A = np.array([[0.9, 0.1], [0.0, 0.8]])
B = np.array([[0.0], [0.5]])


def test_filter_beats_raw_measurements_on_the_true_model():
    rng = np.random.default_rng(1)
    sigma = np.array([0.2, 0.2])
    filt = StateFilter(noise_std=sigma, process_noise_std=[1e-3, 1e-3])
    x = np.zeros(2)
    state = filt.initial(x0=x + rng.normal(0, sigma))
    errors_filtered, errors_raw = [], []
    for k in range(2000):
        u = np.array([np.sign(np.sin(0.1 * k))])
        x = A @ x + B @ u
        y = x + rng.normal(0, sigma)
        state = filt.update(state, A=A, B=B, u_previous=u, y=y)
        errors_filtered.append(state.x - x)
        errors_raw.append(y - x)
        assert np.allclose(state.P, state.P.T) and np.all(np.linalg.eigvalsh(state.P) > 0)
    # The filtered error variance is well below the measurement's (2000 samples: a clear margin).
    assert np.var(errors_filtered) < 0.5 * np.var(errors_raw)


def test_nan_measurement_is_skipped_and_counted():
    filt = StateFilter(noise_std=[0.1, 0.1], process_noise_std=[0.01, 0.01])
    state = filt.initial(x0=[1.0, 0.0])
    after = filt.update(state, A=A, B=B, u_previous=[0.0], y=[np.nan, 0.0])
    np.testing.assert_allclose(after.x, A @ state.x)
    assert after.skipped == 1 and np.all(np.isfinite(after.P))


def test_shape_errors_name_the_argument():
    with pytest.raises(InputError, match="process_noise_std"):
        StateFilter(noise_std=[0.1, 0.1], process_noise_std=[0.1])
    with pytest.raises(InputError, match="x0"):
        StateFilter(noise_std=[0.1, 0.1], process_noise_std=[0.1, 0.1]).initial(x0=[1.0])


def textbook_step(x, P, u, y, Q, R, gate=np.inf):
    """Eq. (24) written with numpy matrices (the reference for the compiled step)."""
    x_pred, P_pred = A @ x + B @ u, A @ P @ A.T + Q
    S_inv = np.linalg.inv(P_pred + R)
    nu = y - x_pred
    if nu @ S_inv @ nu > gate:
        return x_pred, P_pred, "rejected"
    K = P_pred @ S_inv
    I_K = np.eye(len(x)) - K
    return x_pred + K @ nu, I_K @ P_pred @ I_K.T + K @ R @ K.T, "updated"


def test_compiled_step_is_the_textbook_kalman_step():
    rng = np.random.default_rng(3)
    sigma, w = np.array([0.2, 0.1]), np.array([0.05, 0.02])
    filt = StateFilter(noise_std=sigma, process_noise_std=w)
    Q, R = np.diag(w**2), np.diag(sigma**2)
    state = filt.initial(x0=[0.3, -0.1])
    x, P = state.x, state.P
    for k in range(200):
        u = rng.normal(size=1)
        y = rng.normal(size=2) * (30.0 if k % 50 == 49 else 1.0)       # a few spikes for the gate
        state = filt.update(state, A=A, B=B, u_previous=u, y=y, gate=9.0)
        x, P, outcome = textbook_step(x, P, u, y, Q, R, gate=9.0)
        np.testing.assert_allclose(state.x, x, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(state.P, P, rtol=1e-12, atol=1e-16)
    assert state.rejected >= 2 and state.updates + state.rejected == 200
