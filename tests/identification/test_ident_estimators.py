"""Shared invariants of every estimator (one parametrised fixture over METHODS)."""

import dataclasses

import numpy as np
import pytest

from flightid.errors import InputError
from flightid.identification import METHODS, ParameterEstimate, identify, make_estimator
from ident_model import SIGMA, noisy


@pytest.fixture(params=METHODS)
def method(request):
    return request.param


@pytest.fixture
def run(method, fc2, theta_true, flight):
    """60 s of the fighter at a tenth of the nominal noise, every pair the method schedules."""
    x, u = flight
    sigma = 0.1 * SIGMA
    y = noisy(x, sigma, 1, seed=99)[0]
    estimator = make_estimator(method, structure=fc2, noise_std=sigma)
    first = estimator.initial(theta0=0.5 * theta_true)
    est = first
    for k in range(0, u.shape[0], estimator.ell):
        est = estimator.update(est, y=y[k], u=u[k], y_next=y[k + 1])
    return estimator, first, est, y, u


def test_estimate_is_a_new_frozen_value(run, method):
    estimator, first, est, y, u = run
    assert isinstance(est, ParameterEstimate) and est is not first
    assert first.updates == 0 and est.updates == len(range(0, u.shape[0], estimator.ell))
    with pytest.raises(dataclasses.FrozenInstanceError):
        est.q = est.q
    with pytest.raises(ValueError):
        est.q[0] = 1.0                          # read-only arrays
    np.testing.assert_array_equal(first.q, 0.5 * est.structure.unknowns(first.theta) * 2)
    assert estimator.options["method"] == method
    assert "innovation" in est.diagnostics and np.isfinite(est.diagnostics["nis"])


def test_P_symmetric_positive_definite_and_finite(run):
    _, _, est, _, _ = run
    assert est.P.shape == (12, 12)
    assert np.all(np.isfinite(est.P)) and np.all(np.isfinite(est.q))
    np.testing.assert_allclose(est.P, est.P.T, rtol=0, atol=1e-14 * np.abs(est.P).max())
    assert np.linalg.eigvalsh(est.P)[0] > 0


def test_converges_at_high_snr(run, method, fc2, theta_true):
    _, first, est, y, u = run
    q = fc2.unknowns(theta_true)
    if method == "sa":
        # Stochastic approximation is slow (the paper's finding): in 60 s it need only
        # reduce the one-step prediction error of the identified rows, not the parameter error.
        def residual(theta):
            rows = [0, 2]
            pred = np.hstack([y[:-1], u]) @ theta.T
            return np.linalg.norm((y[1:] - pred)[:, rows])
        assert residual(est.theta) < 0.8 * residual(first.theta)
    else:
        # Every other method gets within 10 % of the initial error in 60 s.
        assert np.linalg.norm(est.q - q) < 0.1 * np.linalg.norm(first.q - q)


def test_nan_pair_skipped_and_counted(run, method):
    estimator, _, est, y, u = run
    after = estimator.update(est, y=np.full(4, np.nan), u=u[0], y_next=y[1])
    assert after.skipped == est.skipped + 1 and after.updates == est.updates
    np.testing.assert_array_equal(after.q, est.q)
    np.testing.assert_array_equal(after.P, est.P)
    after = estimator.update(after, y=y[0], u=np.array([np.inf, 0.0]), y_next=y[1])
    assert after.skipped == est.skipped + 2


def test_shape_errors_name_argument(run):
    estimator, _, est, y, u = run
    with pytest.raises(InputError, match=r"^Dimensions of `u` \(3,\) are inconsistent\. Expected \(2,\)\.$"):
        estimator.update(est, y=y[0], u=np.zeros(3), y_next=y[1])
    with pytest.raises(InputError, match=r"^Dimensions of `P0` \(3, 4\) are inconsistent\. Expected \(12, 12\)\.$"):
        estimator.initial(q0=est.q, P0=np.ones((3, 4)))


def test_identify_matches_manual_loop(method, fc2, theta_true, flight):
    x, u = flight
    y = noisy(x, SIGMA, 1, seed=1)[0]
    result = identify(y, u, fc2, method=method, noise_std=SIGMA, theta0=0.5 * theta_true)
    estimator = make_estimator(method, structure=fc2, noise_std=SIGMA)
    est = estimator.initial(theta0=0.5 * theta_true)
    for k in range(0, 300, estimator.ell):
        est = estimator.update(est, y=y[k], u=u[k], y_next=y[k + 1])
    np.testing.assert_array_equal(result.theta, est.theta)
    np.testing.assert_array_equal(result.P, est.P)
    assert result.history.shape == (len(range(0, 300, estimator.ell)), 12)
    np.testing.assert_array_equal(result.history[-1], est.q)
    np.testing.assert_array_equal(result.sample_index, np.arange(0, 300, estimator.ell))
    assert result.method == method and result.options == estimator.options


def test_unknown_method_and_option():
    with pytest.raises(InputError, match="Unknown method 'rls'"):
        make_estimator("rls", structure=None, noise_std=1.0)


def test_unknown_option_is_input_error(fc2):
    with pytest.raises(InputError, match="takes no option 'bias_reduction'; its options: .*forgetting"):
        make_estimator("wls", structure=fc2, noise_std=SIGMA, bias_reduction=True)
    # (a value of the wrong kind escaped as a ValueError traceback)
    with pytest.raises(InputError, match="value of the wrong kind"):
        make_estimator("mv", structure=fc2, noise_std=SIGMA, process_noise="x")


def test_identify_shape_errors(fc2, flight):
    x, u = flight
    with pytest.raises(InputError, match=r"`y` \(300, 4\).*Expected \(301, 4\)"):
        identify(x[:-1], u, fc2, noise_std=SIGMA)
    with pytest.raises(InputError, match=r"`u` \(300, 3\).*Expected \(N, 2\)"):
        identify(x, np.zeros((300, 3)), fc2, noise_std=SIGMA)


def test_a_widened_covariance_reaches_every_method(run, method):
    # A loop that detects a change widens P; the filters that carry a joint covariance (the EKF)
    # ignored it once, and change detection did nothing for them.
    estimator, _, est, y, u = run
    k = len(u) - 2
    plain = estimator.update(est, y=y[k], u=u[k], y_next=y[k + 1])
    widened = estimator.update(est.widened(relative_std=0.2, absolute_std=1e-3), y=y[k], u=u[k], y_next=y[k + 1])
    assert np.all(np.diag(widened.P) > np.diag(plain.P))


def test_a_method_that_says_it_ignores_the_input_noise_cross_covariance_does(run):
    # The loop computes the cross-covariance only for the methods that read it.
    estimator, _, est, y, u = run
    k = len(u) - 2
    cross = np.full((len(u[k]), len(y[k])), 1e-4)
    with_cross = estimator.update(est, y=y[k], u=u[k], y_next=y[k + 1], input_noise_cross_covariance=cross)
    without = estimator.update(est, y=y[k], u=u[k], y_next=y[k + 1])
    assert np.array_equal(with_cross.q, without.q) is not estimator.reads_input_noise_cross_covariance
