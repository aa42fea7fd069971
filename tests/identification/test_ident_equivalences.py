"""Exact equivalences: WLS == batch weighted least squares, MV on noise-free data == RLS,
random walk with Q = 0 == constant form."""

import numpy as np
import pytest

from flightid.identification import MinimumVariance, ParameterStructure, WeightedLeastSquares
from flightid.identification.structure import pseudo_measurement, regressor
from ident_model import SIGMA, noisy


def test_wls_with_large_P0_equals_batch_weighted_lstsq(fc2, theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=11)[0]
    wls = WeightedLeastSquares(structure=fc2, noise_std=SIGMA)
    est = wls.initial(theta0=0.5 * theta_true, P0=1e8)
    rows, rhs = [], []
    w = 1.0 / SIGMA                            # R^-1/2
    for k in range(u.shape[0]):
        est = wls.update(est, y=y[k], u=u[k], y_next=y[k + 1])
        phi = np.concatenate([y[k], u[k]])
        rows.append(w[:, None] * regressor(fc2, phi))
        rhs.append(w * pseudo_measurement(fc2, phi, y[k + 1]))
    q_batch, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    # The prior 1e-8 I in the information matrix perturbs q by ~1e-8 relative.
    np.testing.assert_allclose(est.q, q_batch, rtol=1e-6, atol=1e-7)
    info = sum(r.T @ r for r in rows)
    np.testing.assert_allclose(est.P, np.linalg.inv(info), rtol=1e-5, atol=1e-12)


def _rls_noise_free(q, P, C, z):
    """Textbook RLS with a zero measurement covariance (independent of the library)."""
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T)
    return q + K @ (z - C @ q), P - K @ C @ P


@pytest.mark.parametrize("noise_model", ["exact", "literal"])
@pytest.mark.parametrize("second_moment", ["conditional", "prior"])
def test_mv_on_noise_free_data_equals_rls(theta_true, flight, noise_model, second_moment):
    # Every row identified (so C M C^T is invertible without noise); with sigma = 0 omega,
    # R_eq and the bias correction vanish and MV must be RLS.
    structure = ParameterStructure.rows_unknown(theta_true, rows=range(4))
    x, u = flight
    mv = MinimumVariance(structure=structure, noise_std=np.zeros(4), noise_model=noise_model,
                         second_moment=second_moment, bias_reduction=True)
    rng = np.random.default_rng(3)
    G = rng.standard_normal((24, 24))
    P0 = G @ G.T / 24 + np.eye(24)
    est = mv.initial(theta0=0.5 * theta_true, P0=P0)
    q, P = est.q.copy(), P0.copy()
    # 6 unknowns per row: after 6 updates (ell = 2 pairs) the noise-free problem is solved.
    for k in range(0, 12, 2):
        est = mv.update(est, y=x[k], u=u[k], y_next=x[k + 1])
        phi = np.concatenate([x[k], u[k]])
        q, P = _rls_noise_free(q, P, regressor(structure, phi), pseudo_measurement(structure, phi, x[k + 1]))
        np.testing.assert_allclose(est.q, q, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(est.theta, theta_true, atol=1e-7)


@pytest.mark.parametrize("second_moment", ["conditional", "prior"])
def test_random_walk_with_zero_Q_equals_constant_form(fc2, theta_true, flight, second_moment):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=5)[0]
    constant = MinimumVariance(structure=fc2, noise_std=SIGMA, second_moment=second_moment)
    walk = MinimumVariance(structure=fc2, noise_std=SIGMA, second_moment=second_moment,
                           process_noise=np.zeros((12, 12)))
    assert walk.options["random_walk"] and not constant.options["random_walk"]
    a = constant.initial(theta0=0.5 * theta_true)
    b = walk.initial(theta0=0.5 * theta_true)
    for k in range(0, 300, 2):
        a = constant.update(a, y=y[k], u=u[k], y_next=y[k + 1])
        b = walk.update(b, y=y[k], u=u[k], y_next=y[k + 1])
    np.testing.assert_allclose(b.q, a.q, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b.P, a.P, rtol=1e-12, atol=1e-18)


def test_random_walk_inflates_P(fc2, theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=5)[0]
    Q = 1e-6 * np.eye(12)
    constant = MinimumVariance(structure=fc2, noise_std=SIGMA)
    walk = MinimumVariance(structure=fc2, noise_std=SIGMA, process_noise=Q)
    a, b = constant.initial(theta0=0.5 * theta_true), walk.initial(theta0=0.5 * theta_true)
    for k in range(0, 300, 2):
        a = constant.update(a, y=y[k], u=u[k], y_next=y[k + 1])
        b = walk.update(b, y=y[k], u=u[k], y_next=y[k + 1])
    # P(k) with Q stays above the constant form's (M = P + Q, eq. 26); tolerance 0.
    assert np.all(np.linalg.eigvalsh(b.P - a.P) > -1e-15)
    assert np.trace(b.P) > np.trace(a.P)
