"""Monte Carlo statistics on the fighter lateral model (fixed seeds, bounds from the run count).

60 noise seeds, the same inputs, 300 s (750 identifications at ell = 2, estimates from 50 % of
truth), noise 2, 1, 0.5, 1 deg on p, r, beta, phi. A standard error is the run-to-run standard
deviation over sqrt(runs); "within 3 standard errors" is per parameter. The known rows are exact
here, so the paper's claims are checked with MV keeping their correlations (known_rows="correlated",
docs/method.md section 2); the library's default drops them, which leaves a larger but still small share of
the raw bias.
"""

import numpy as np
import pytest

from flightid.identification import identify
from ident_model import SIGMA, discrete_model, noisy, simulate

RUNS = 60
N = 1500  # 300 s at T = 0.2 s


@pytest.fixture(scope="module")
def monte_carlo(fc2):
    theta = discrete_model()
    x, u = simulate(theta, N)
    Y = noisy(x, SIGMA, RUNS, seed=20240601)
    q_true = fc2.unknowns(theta)
    configs = {
        "mv": dict(method="mv", known_rows="correlated"),
        "mv_plain": dict(method="mv", known_rows="correlated", bias_reduction=False),
        "mv_independent": dict(method="mv"),
        "mv_independent_plain": dict(method="mv", bias_reduction=False),
        "wls": dict(method="wls", ell=2),      # the same disjoint pairs as MV
    }
    errors = {}
    for name, options in configs.items():
        final = [identify(Y[r], u, fc2, noise_std=SIGMA, theta0=0.5 * theta, **options).theta
                 for r in range(RUNS)]
        errors[name] = np.array([fc2.unknowns(t) for t in final]) - q_true
    return errors


def _bias_and_se(err):
    return err.mean(axis=0), err.std(axis=0, ddof=1) / np.sqrt(err.shape[0])


def test_bias_reduced_mv_is_unbiased_where_wls_is_not(monte_carlo, fc2):
    bias, se = _bias_and_se(monte_carlo["mv"])
    assert np.all(np.abs(bias) < 3 * se), dict(zip(fc2.names, np.round(bias / se, 1), strict=True))
    wls_bias, wls_se = _bias_and_se(monte_carlo["wls"])
    # WLS: clearly biased (beyond 3 standard errors) on most parameters.
    assert np.sum(np.abs(wls_bias) > 3 * wls_se) >= 8


@pytest.mark.parametrize("name", ["a13", "b11", "b12", "a33"])
def test_bias_reduction_cuts_the_bias_of_insensitive_parameters(monte_carlo, fc2, name):
    j = fc2.names.index(name)
    reduced, se_r = _bias_and_se(monte_carlo["mv"][:, j])
    plain, se_p = _bias_and_se(monte_carlo["mv_plain"][:, j])
    # The bias must drop by more than 3 standard errors of the difference.
    assert abs(plain) - abs(reduced) > 3 * np.hypot(se_r, se_p)


def test_with_independent_known_rows_the_correction_removes_most_of_the_bias(monte_carlo):
    reduced, _ = _bias_and_se(monte_carlo["mv_independent"])
    plain, se = _bias_and_se(monte_carlo["mv_independent_plain"])
    resolved = np.abs(plain) > 10 * se             # the biases these runs measure well (9 of 12)
    assert resolved.sum() >= 6
    # (Measured: at most a fifth of each remains; the largest left is 4.3 standard errors, against 87.)
    assert np.all(np.abs(reduced[resolved]) < 0.25 * np.abs(plain[resolved]))
