"""Discrete linear-quadratic regulator gain (the feedback u2 of docs/method.md section 8)."""

import numpy as np

from flightid.arrays import as_array
from flightid.compiled import (
    DOUBLING_MAX_ITERATIONS,
    DOUBLING_TOLERANCE,
    is_positive_definite,
    jit,
    plus,
    product,
    riccati_doubling,
    solve_in_place,
)
from flightid.control.errors import ControlError
from flightid.errors import InputError

# Relative tolerance of the PBH rank test.
STABILISABILITY_TOLERANCE = 1e-9
# Relative tolerance of the symmetry and definiteness checks on the weights.
WEIGHT_TOLERANCE = 1e-9


def spectral_radius(matrix):
    """Largest eigenvalue modulus of a square matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def unstabilisable_modes(A, B, *, tolerance=STABILISABILITY_TOLERANCE):
    """Eigenvalues of ``A`` on or outside the unit circle that ``B`` cannot move.

    PBH test: an eigenvalue ``z`` with ``|z| >= 1`` is uncontrollable when ``[A - z I, B]`` loses
    rank, judged by its smallest singular value against ``tolerance * max(1, ||[A B]||)``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    tolerance : float
        Relative rank tolerance.

    Returns
    -------
    list of complex
        Empty when (A, B) is stabilisable.
    """
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))
    found = []
    for z in np.linalg.eigvals(A):
        if abs(z) < 1.0 - tolerance:
            continue
        pencil = np.hstack([A - z * np.eye(n), B])
        if np.linalg.svd(pencil, compute_uv=False)[-1] <= tolerance * scale:
            found.append(complex(z))
    return found


def lqr_gain(A, B, *, Q, R):
    """Discrete LQR gain ``K`` minimising ``sum x^T Q x + u^T R u`` with ``u = -K x``.

    This is the feedback gain of the Alag–Kaufman law (paper section 8.1, docs/method.md section 8):
    ``u2 = K (x_m - x_p)`` makes the following error obey ``e(k+1) = (A - B K) e(k)``. The
    Riccati equation is solved by structure-preserving doubling (``solve_dare_doubling``:
    the solution of python-control's ``control.dlqr`` to about 1e-15 here, in a fraction of its time, which
    is most of a linear-plant campaign's cost since the gains are re-designed every second);
    ``control.dlqr`` is the fallback when doubling does not converge.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    B : array_like, shape (n, m)
        Discrete input matrix.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semi-definite.
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite.

    Returns
    -------
    K : ndarray, shape (m, n)
        Gain with ``A - B K`` stable (spectral radius below one).

    Raises
    ------
    InputError
        Shapes inconsistent, non-finite entries, or weights not symmetric / definite.
    ControlError
        (A, B) is not stabilisable, the Riccati equation has no stabilising solution, or the
        result does not stabilise ``A - B K``.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0] if A.ndim == 2 else "n"
    A = as_array(A, name="A", shape=(n, n), finite=True)
    B = as_array(B, name="B", shape=(n, "m"), finite=True)
    m = B.shape[1]
    Q = as_array(Q, name="Q", shape=(n, n), finite=True)
    R = as_array(R, name="R", shape=(m, m), finite=True)
    check_weight(Q, name="Q", definite=False)
    check_weight(R, name="R", definite=True)
    return stabilising_gain(A, B, Q, R)


def stabilising_gain(A, B, Q, R):
    """The gain ``K`` of :func:`lqr_gain` for checked arrays and weights, ``A - B K`` stable.

    Doubling, then the stability test :func:`is_schur_stable`, compiled; :func:`fallback_gain`
    when either fails.
    """
    with np.errstate(over="ignore", invalid="ignore"):   # (numpy path) a divergence is reported as failure
        solved, K = doubling_gain(*(np.ascontiguousarray(M, dtype=float) for M in (A, B, Q, R)),
                                  DOUBLING_TOLERANCE, DOUBLING_MAX_ITERATIONS)
    return K if solved else fallback_gain(A, B, Q, R)


def fallback_gain(A, B, Q, R):
    """``K`` when doubling failed. A stabilising Riccati solution proves (A, B) stabilisable, so
    the PBH test runs only now, to say why; :func:`control.dlqr` is tried next. Raises
    :class:`ControlError` when no stabilising gain results."""
    stuck = unstabilisable_modes(A, B)
    if stuck:
        modes = ", ".join(f"{z:.4g}" for z in stuck)
        raise ControlError(f"(A, B) is not stabilisable: B cannot move the eigenvalue(s) {modes}.")
    # python-control imports matplotlib and scipy.signal (about a second): only this rare path needs it.
    import control

    try:
        with np.errstate(over="ignore", invalid="ignore"):   # a non-finite result is reported below
            K, _, _ = control.dlqr(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ControlError(f"discrete Riccati equation failed: {exc}") from None
    K = np.asarray(K, dtype=float)
    if not np.all(np.isfinite(K)):
        raise ControlError("discrete Riccati equation gave a non-finite gain.")
    radius = spectral_radius(A - B @ K)
    if radius >= 1.0:
        raise ControlError(f"LQR gain does not stabilise: spectral radius of A - B K is {radius:.6g}.")
    return K


@jit
def doubling_gain(A, B, Q, R, tolerance, max_iterations):
    """(solved, K): ``K = (R + B^T X B)^-1 B^T X A`` from the doubling solution X, and solved
    only when ``A - B K`` passes :func:`is_schur_stable`; one compiled call without LAPACK."""
    converged, X = riccati_doubling(A, B, Q, R, tolerance, max_iterations)
    if not converged:
        return False, np.zeros((B.shape[1], A.shape[0]))
    BtX = product(B.T, X)
    K = product(BtX, A)
    solved = solve_in_place(plus(R, product(BtX, B), 1.0), K)
    return solved and is_schur_stable(plus(A, product(B, K), -1.0)), K


@jit
def is_schur_stable(M):
    """True when every eigenvalue of M lies inside the unit circle.

    Lyapunov: exactly then ``X - M^T X M = I`` has a positive definite solution. Solved as the
    n^2 x n^2 system ``(I - M^T kron M^T) vec X = vec I`` (16 x 16 here), which needs no
    eigenvalues (whose LAPACK call, cold after JSBSim's steps, cost more than the whole design).
    """
    n = M.shape[0]
    system, vec_identity = np.empty((n * n, n * n)), np.zeros((n * n, 1))
    for i in range(n):
        vec_identity[i * n + i, 0] = 1.0
        for j in range(n):
            for k in range(n):
                for l in range(n):
                    system[i * n + j, k * n + l] = (1.0 if (i == k and j == l) else 0.0) - M[k, i] * M[l, j]
    if not solve_in_place(system, vec_identity):
        return False
    # X is symmetric up to round-off; the factorisation reads its lower triangle.
    return is_positive_definite(vec_identity.reshape(n, n))


def bryson_input_weight(input_limits_rad, m):
    """Bryson's rule on the inputs, R = diag(1 / u_max^2), with u_max the ``m`` surface limits [rad]."""
    limits = as_array(input_limits_rad, name="input_limits_rad", shape=(m,), finite=True)
    if np.any(limits <= 0):
        raise InputError(f"`input_limits_rad` {limits.tolist()} has entries <= 0. Expected > 0.")
    return np.diag(1.0 / np.square(limits))


def check_weight(W, *, name, definite):
    """Raise :class:`InputError` unless ``W`` is symmetric and positive (semi-)definite."""
    scale = max(1.0, float(np.max(np.abs(W))))
    if np.max(np.abs(W - W.T)) > WEIGHT_TOLERANCE * scale:
        raise InputError(f"`{name}` is not symmetric.")
    smallest = float(np.min(np.linalg.eigvalsh((W + W.T) / 2)))
    if definite and smallest <= 0.0:
        raise InputError(f"`{name}` is not positive definite (smallest eigenvalue {smallest:.3g}).")
    if not definite and smallest < -WEIGHT_TOLERANCE * scale:
        raise InputError(
            f"`{name}` is not positive semi-definite (smallest eigenvalue {smallest:.3g})."
        )
