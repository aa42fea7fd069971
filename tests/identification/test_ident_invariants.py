"""Invariants and bad input of MV and WLS (every estimator: test_ident_estimators.py)."""

import numpy as np
import pytest

from flightid.errors import EstimatorError, InputError
from flightid.identification import InnovationCovarianceError, MinimumVariance, WeightedLeastSquares
from ident_model import SIGMA, noisy, simulate


def test_P_stays_symmetric_positive_definite_over_1e5_updates(fc2, theta_true):
    updates = 100_000
    x, u = simulate(theta_true, 2 * updates)
    y = noisy(x, SIGMA, 1, seed=7)[0]
    mv = MinimumVariance(structure=fc2, noise_std=SIGMA)
    est = mv.initial(theta0=0.5 * theta_true)
    lam_max = []
    for i, k in enumerate(range(0, 2 * updates, 2)):
        est = mv.update(est, y=y[k], u=u[k], y_next=y[k + 1])
        if i + 1 in (1_000, 100_000):
            lam_max.append(np.linalg.eigvalsh(est.P)[-1])
    P = est.P
    assert est.updates == updates
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(est.q))
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P)[0] > 0
    np.linalg.cholesky(P)
    # Largest eigenvalue ~ 1/k (section 6): 100x the updates -> about 1/100 (factor 3 either way).
    assert 1 / 300 < lam_max[1] / lam_max[0] < 3 / 100


@pytest.mark.parametrize("cls", [MinimumVariance, WeightedLeastSquares])
def test_zero_noise_on_a_known_row_raises_named_error(cls, fc2, theta_true, flight):
    x, u = flight
    sigma = np.zeros(4)                          # rows r, phi: no unknowns and no noise -> S singular
    est_ = cls(structure=fc2, noise_std=sigma)
    est = est_.initial(theta0=0.5 * theta_true)
    with pytest.raises(InnovationCovarianceError, match="not positive definite") as info:
        est_.update(est, y=x[0] + 0.01, u=u[0], y_next=x[1])
    assert isinstance(info.value, EstimatorError) and isinstance(info.value, ArithmeticError)


def test_non_finite_pair_is_skipped_and_counted(fc2, theta_true, flight):
    x, u = flight
    mv = MinimumVariance(structure=fc2, noise_std=SIGMA)
    est = mv.update(mv.initial(theta0=0.5 * theta_true), y=x[0], u=u[0], y_next=x[1])
    for bad in ({"y": np.r_[np.nan, x[2, 1:]]}, {"u": np.r_[u[2, 0], np.inf]}, {"y_next": np.full(4, -np.inf)}):
        pair = {"y": x[2], "u": u[2], "y_next": x[3], **bad}
        after = mv.update(est, **pair)
        assert after.skipped == est.skipped + 1 and after.updates == est.updates
        np.testing.assert_array_equal(after.q, est.q)
        np.testing.assert_array_equal(after.P, est.P)
        est = after
    assert est.skipped == 3


@pytest.mark.parametrize("kwargs, name, expected", [
    ({"y": np.zeros(3)}, "y", "(4,)"),
    ({"u": np.zeros((2, 1))}, "u", "(2,)"),
    ({"y_next": np.zeros(5)}, "y_next", "(4,)"),
])
def test_update_shape_errors(fc2, theta_true, kwargs, name, expected):
    mv = MinimumVariance(structure=fc2, noise_std=SIGMA)
    est = mv.initial(theta0=theta_true)
    pair = {"y": np.zeros(4), "u": np.zeros(2), "y_next": np.zeros(4), **kwargs}
    shape = str(tuple(np.shape(kwargs[name])))
    with pytest.raises(InputError) as info:
        mv.update(est, **pair)
    assert str(info.value) == f"Dimensions of `{name}` {shape} are inconsistent. Expected {expected}."


def test_initial_and_constructor_shape_errors(fc2, theta_true):
    mv = MinimumVariance(structure=fc2, noise_std=SIGMA)
    with pytest.raises(InputError, match=r"^Dimensions of `P0` \(3, 4\) are inconsistent\. Expected \(12, 12\)\.$"):
        mv.initial(theta0=theta_true, P0=np.eye(3, 4))
    with pytest.raises(InputError, match=r"`theta0` \(4, 5\).*Expected \(4, 6\)"):
        mv.initial(theta0=np.zeros((4, 5)))
    with pytest.raises(InputError, match=r"`noise_std` \(3,\).*Expected \(4,\)"):
        MinimumVariance(structure=fc2, noise_std=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match=r"`process_noise` \(11, 11\).*Expected \(12, 12\)"):
        MinimumVariance(structure=fc2, noise_std=SIGMA, process_noise=np.eye(11))
    with pytest.raises(InputError, match="second_moment"):
        MinimumVariance(structure=fc2, noise_std=SIGMA, second_moment="posterior")
