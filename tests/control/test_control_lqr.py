import numpy as np
import pytest
import scipy.linalg

import control
from flightid.control import ControlError, lqr_gain
from flightid.errors import FlightIdError, InputError

Q = np.diag([1.0, 2.0, 10.0, 1.0])
R = np.diag([3.0, 1.0])


def test_matches_python_control_and_riccati(lateral_discrete):
    A, B = lateral_discrete
    K = lqr_gain(A, B, Q=Q, R=R)
    K_ref, _, _ = control.dlqr(A, B, Q, R)
    np.testing.assert_allclose(K, K_ref, rtol=1e-10, atol=1e-12)
    # independent: K = (R + B^T P B)^-1 B^T P A with P from scipy's DARE
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    np.testing.assert_allclose(K, np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-8, atol=1e-10)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


def test_stabilises_an_unstable_pair():
    A = np.array([[1.1, 0.2], [0.0, 0.95]])
    B = np.array([[1.0], [0.5]])
    K = lqr_gain(A, B, Q=np.eye(2), R=np.eye(1))
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


def test_uncontrollable_but_stable_mode_is_accepted():
    A = np.diag([1.2, 0.5])
    B = np.array([[1.0], [0.0]])
    K = lqr_gain(A, B, Q=np.eye(2), R=np.eye(1))
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


@pytest.mark.parametrize("unstable", [1.2, 1.0])
def test_unstabilisable_pair_raises_control_error(unstable):
    A = np.diag([unstable, 0.5])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ControlError, match="not stabilisable") as info:
        lqr_gain(A, B, Q=np.eye(2), R=np.eye(1))
    assert isinstance(info.value, ArithmeticError)
    assert isinstance(info.value, FlightIdError)


def test_bad_weights_and_shapes(lateral_discrete):
    A, B = lateral_discrete
    with pytest.raises(InputError, match=r"`Q` \(3, 3\) are inconsistent. Expected \(4, 4\)"):
        lqr_gain(A, B, Q=np.eye(3), R=R)
    with pytest.raises(InputError, match=r"`B` \(3, 2\) are inconsistent. Expected \(4, m\)"):
        lqr_gain(A, B[:3], Q=Q, R=R)
    with pytest.raises(InputError, match="positive definite"):
        lqr_gain(A, B, Q=Q, R=np.diag([1.0, 0.0]))
    with pytest.raises(InputError, match="symmetric"):
        lqr_gain(A, B, Q=Q + np.triu(np.ones((4, 4)), 1), R=R)
    with pytest.raises(InputError, match="semi-definite"):
        lqr_gain(A, B, Q=-Q, R=R)


def test_doubling_solves_the_riccati_equation_of_random_systems():
    from flightid.compiled import solve_dare_doubling

    rng = np.random.default_rng(5)
    for _ in range(20):
        A = rng.normal(size=(4, 4)) * 0.6          # often unstable, always controllable here
        B = rng.normal(size=(4, 2))
        Qw = np.diag(rng.uniform(0.1, 10, 4))
        Rw = np.diag(rng.uniform(0.1, 10, 2))
        X = solve_dare_doubling(A, B, Qw, Rw)
        np.testing.assert_allclose(X, scipy.linalg.solve_discrete_are(A, B, Qw, Rw), rtol=1e-8, atol=1e-10)


def test_doubling_reports_non_convergence_instead_of_a_wrong_answer():
    from flightid.compiled import solve_dare_doubling

    # Unstable and unreachable by B: no stabilising solution exists.
    assert solve_dare_doubling(np.diag([1.5, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1)) is None


def test_schur_stability_test_agrees_with_the_eigenvalues():
    from flightid.control.lqr import is_schur_stable

    rng = np.random.default_rng(5)
    for _ in range(500):
        n = int(rng.integers(1, 6))
        M = rng.normal(size=(n, n))
        M *= rng.uniform(0.5, 1.5) / np.max(np.abs(np.linalg.eigvals(M)))
        radius = np.max(np.abs(np.linalg.eigvals(M)))
        if abs(radius - 1.0) > 1e-6:      # (a draw within 1e-6 of the circle is a tie to round-off)
            assert is_schur_stable(M) == (radius < 1.0)


def test_thin_svd_reconstructs_and_matches_lapack():
    from flightid.compiled import thin_svd

    rng = np.random.default_rng(6)
    for _ in range(300):
        n = int(rng.integers(2, 7))
        m = int(rng.integers(1, n + 1))
        a = rng.normal(size=(n, m)) * 10.0 ** rng.uniform(-3, 3, size=m)
        U, s, V = thin_svd(a)
        reference = np.linalg.svd(a, compute_uv=False)
        np.testing.assert_allclose(np.sort(s)[::-1], reference, rtol=1e-12, atol=1e-14 * reference[0])
        np.testing.assert_allclose((U * s) @ V.T, a, atol=1e-13 * reference[0])
        np.testing.assert_allclose(V.T @ V, np.eye(m), atol=1e-13)
