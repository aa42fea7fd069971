"""MV's on-line estimate of the measurement noise (beyond the paper)."""

import numpy as np

from flightid.identification import MinimumVariance
from ident_model import SIGMA, noisy, simulate


def test_mv_estimates_noise_online(fc2, theta_true):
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
