"""The state filter of eq. (24)."""

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import StateFilter
from ident_model import SIGMA, noisy

A = np.array([[0.9, 0.1], [0.0, 0.8]])
B = np.array([[0.0], [0.5]])


def test_state_filter_on_true_matrices_beats_raw_measurements(theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=2)[0]
    A4, B4 = theta_true[:, :4], theta_true[:, 4:]
    filt = StateFilter(noise_std=SIGMA, process_noise_std=0.1 * SIGMA)
    state = filt.initial(x0=y[0])
    errors = []
    for k in range(1, 301):
        state = filt.update(state, A=A4, B=B4, u_previous=u[k - 1], y=y[k])
        errors.append(state.x - x[k])
        np.testing.assert_allclose(state.P, state.P.T, atol=1e-18)
        assert np.all(np.linalg.eigvalsh(state.P) > 0)
    errors = np.array(errors[50:])
    # Filtered RMS error below the measurement noise on every state (bounded, Theorem 2).
    assert np.all(np.sqrt((errors**2).mean(axis=0)) < SIGMA)
    assert state.updates == 300


def test_missing_channels_are_left_out_and_counted():
    filt = StateFilter(noise_std=[0.1, 0.2], process_noise_std=[0.01, 0.01])
    state = filt.initial(x0=[1.0, 0.0])
    # One channel missing: the update uses the other, as the textbook filter with H = [0 1].
    partial = filt.update(state, A=A, B=B, u_previous=[0.0], y=[np.nan, 0.3])
    H, R = np.array([[0.0, 1.0]]), np.array([[0.2**2]])
    P_pred = A @ state.P @ A.T + filt.Q
    K = P_pred @ H.T @ np.linalg.inv(H @ P_pred @ H.T + R)
    np.testing.assert_allclose(partial.x, A @ state.x + K @ (np.array([0.3]) - H @ A @ state.x), rtol=1e-12)
    I_KH = np.eye(2) - K @ H
    np.testing.assert_allclose(partial.P, I_KH @ P_pred @ I_KH.T + K @ R @ K.T, rtol=1e-12)
    np.testing.assert_allclose(partial.gain, np.hstack([np.zeros((2, 1)), K]), rtol=1e-12)   # none of y[0]
    assert partial.updates == 1 and partial.partial == 1 and partial.skipped == 0
    # Every channel missing: predict only.
    after = filt.update(state, A=A, B=B, u_previous=[0.0], y=[np.nan, np.nan])
    np.testing.assert_allclose(after.x, A @ state.x)
    assert after.skipped == 1 and after.updates == 0 and np.all(np.isfinite(after.P)) and np.trace(after.P) > 0
    np.testing.assert_array_equal(after.gain, 0.0)                   # y(k) entered nothing
    with pytest.raises(InputError, match=r"`A` \(2, 3\).*Expected \(2, 2\)"):
        filt.update(state, A=np.zeros((2, 3)), B=B, u_previous=[0.0], y=[0.0, 0.0])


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
        if outcome == "updated":        # Ks = P(k|k) R^-1 for the optimal gain
            np.testing.assert_allclose(state.gain, P @ np.linalg.inv(R), rtol=1e-9, atol=1e-12)
    assert state.rejected >= 2 and state.updates + state.rejected == 200
