"""What the data allow: the reachable model and the Cramér–Rao bounds of an identification (docs/method.md section 11).

All of these take the *true* flown trajectory (states x(k), applied inputs u(k)), which only a
simulation has; they score an estimator against what no estimator could beat on that flight.

- The **reachable model**: the noise-free least-squares fit of the pairs (x(k), u(k)) -> x(k+1)
  the identifier used (:func:`reachable_fit`). On the linear plant it is the truth model; on the
  nonlinear aircraft it is the best linear model of the manoeuvre flown, which moves away from the
  trim linearisation as the amplitude grows.
- The **equation-error bound** (:func:`equation_error_information`): for z(k) = C(k) q + e(k) with
  e(k) = eta(k+1) - A eta(k) and known regressors, the Fisher information of the pairs. Disjoint
  pairs are independent, Cov(e) = R + A R A^T; consecutive pairs (k, k+1) share eta(k+1), so
  Cov(e(k), e(k+1)) = -R A^T and the information is that of the block-tridiagonal covariance,
  accumulated by its block LDL^T recursion

      D_0 = S_0,   L_j = S_1^T D_{j-1}^-1,   D_j = S_0 - L_j S_1,   C~_j = C_j - L_j C~_{j-1}
      I  += C~_j^T D_j^-1 C~_j                       (S_0 = R + A R A^T, S_1 = -R A^T)

- The **filter-error bound** (:func:`filter_error_information`, the output-error form with a
  given process noise; the evaluation uses the measurement noise's level, where the EKF starts):
  the information of the one-step predictions of a steady-state Kalman filter on (A, B), through
  their sensitivities to q

      s(k+1) = A (I - K) s(k) + C(x(k), u(k)),    I += s^T (P + R)^-1 s

  With K -> 0 it is output error; the filter's gain keeps it finite on an unstable spiral. An
  estimator that filters the regressors through the model (the EKF on [x; q]) can beat the
  equation-error bound toward this one.

``bound_std`` turns an information into standard deviations: sqrt(diag I^-1), infinite while I is
singular (a parameter not yet excited).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flightid.compiled import cholesky_inverse, jit, plus, product, solve_dare_doubling, solve_in_place
from flightid.identification.structure import ParameterStructure, pseudo_measurement, regressor

__all__ = ["bound_std", "equation_error_information", "filter_error_information", "reachable_fit"]


def reachable_fit(structure: ParameterStructure, phi: np.ndarray, x_next: np.ndarray) -> np.ndarray:
    """The noise-free least-squares fit q (p,) of the pairs phi (N, n+m) -> x_next (N, n).

    Each unknown belongs to one row of [A B], so the rows are fitted each on their own (no
    weighting could change an exact fit's rows into one another). NaN where a row's regressors
    do not determine it yet.
    """
    q = np.full(structure.n_unknowns, np.nan)
    z = pseudo_measurement(structure, phi, x_next)                      # (N, n)
    for row in structure.rows_with_unknowns.tolist():
        mine = np.flatnonzero(structure.rows == row)
        regressors = phi[:, structure.cols[mine]]                         # (N, unknowns of the row)
        if len(regressors) >= len(mine):
            # lstsq's rank has matrix_rank's default tolerance (s > eps max(N, p) s_max).
            fitted, _, rank, _ = np.linalg.lstsq(regressors, z[:, row], rcond=None)
            if rank == len(mine):
                q[mine] = fitted
    return q


def equation_error_information(structure: ParameterStructure, phi: np.ndarray, pair_starts: np.ndarray, *,
                               noise_var: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Cumulative Fisher information (N, p, p) after each pair, module docstring.

    Parameters
    ----------
    phi : ndarray (N, n+m)
        The true regressors [x(k); u(k)] of the pairs, in order.
    pair_starts : ndarray of int (N,)
        k of each pair: where two follow each other (k, k+1) their equation errors correlate.
    noise_var : ndarray (n,)
        sigma^2 of the measurement noise.
    A : ndarray (n, n)
        The state matrix of the equation error (the reachable one).
    """
    C = regressor(structure, phi)                                        # (N, n, p)
    R = np.diag(noise_var)
    S0, S1 = R + A @ R @ A.T, -R @ A.T
    information = np.empty((len(C), structure.n_unknowns, structure.n_unknowns))
    if not _equation_error_recursion(np.ascontiguousarray(C, dtype=float), np.asarray(pair_starts, dtype=np.int64),
                                     S0, np.ascontiguousarray(S1), information):
        raise np.linalg.LinAlgError("equation_error_information: singular equation-error covariance")
    return information


@jit
def _equation_error_recursion(C, pair_starts, S0, S1, information):
    """The block LDL^T recursion of the module docstring, pair by pair (as numpy calls on 4 x 8
    blocks it was most of a campaign run's scoring); False when a D_j is singular."""
    N, n, p = C.shape
    D, C_tilde, total = S0, np.empty((n, p)), np.zeros((p, p))
    for j in range(N):
        if j and pair_starts[j] == pair_starts[j - 1] + 1:
            L_T = S1.copy()                                         # L_j^T = D_{j-1}^-T S_1
            if not solve_in_place(D.T.copy(), L_T):
                return False
            D = plus(S0, product(L_T.T, S1), -1.0)                  # D_j = S_0 - L_j S_1
            C_tilde = plus(C[j], product(L_T.T, C_tilde), -1.0)     # C~_j = C_j - L_j C~_{j-1}
        else:
            D, C_tilde = S0, C[j].copy()
        weighted = C_tilde.copy()                                   # D_j^-1 C~_j
        if not solve_in_place(D.copy(), weighted):
            return False
        total = plus(total, product(C_tilde.T, weighted), 1.0)     # I += C~_j^T D_j^-1 C~_j
        information[j] = total
    return True


def filter_error_information(structure: ParameterStructure, A: np.ndarray, B: np.ndarray, x: np.ndarray,
                             u: np.ndarray, *, noise_var: np.ndarray, process_var: np.ndarray) -> np.ndarray:
    """Fisher information (p, p) of a steady-state Kalman filter's predictions on (A, B) over the
    trajectory x (N+1, n), u (N, m), module docstring. ``process_var`` (n,) is the filter's Q."""
    n = A.shape[0]
    R = np.diag(noise_var)
    # Steady-state prediction covariance P of x(k+1|k), the filter's gain K = P (P + R)^-1. The
    # Riccati equation is solved in units of each state's noise (D = R^1/2: A -> D^-1 A D, R -> I,
    # P = D P' D), so that its conditioning does not depend on the noise level (a noise-free run's
    # 1e-9 rad made it fail).
    d = np.sqrt(np.asarray(noise_var, dtype=float))
    scaled_A, scaled_Q = (A * d[None, :] / d[:, None]).T, np.diag(np.asarray(process_var) / d**2)
    scaled = solve_dare_doubling(scaled_A, np.eye(n), scaled_Q, np.eye(n))   # compiled; a twentieth of scipy's cost
    if scaled is None:
        scaled = scipy.linalg.solve_discrete_are(scaled_A, np.eye(n), scaled_Q, np.eye(n))
    P = d[:, None] * scaled * d[None, :]
    S_inv = np.linalg.inv(P + R)
    K = P @ S_inv
    closed = A @ (np.eye(n) - K)
    C = regressor(structure, np.hstack([x[:-1], u]))                     # (N, n, p)
    information = np.zeros((structure.n_unknowns,) * 2)
    _filter_error_recursion(np.ascontiguousarray(C, dtype=float), closed, S_inv, information)
    return information


@jit
def _filter_error_recursion(C, closed, S_inv, information):
    """information += s^T S^-1 s along s(k+1) = closed s(k) + C(k), sample by sample."""
    N, n, p = C.shape
    s, total = np.zeros((n, p)), information.copy()
    for k in range(N):
        s = plus(C[k], product(closed, s), 1.0)
        total = plus(total, product(product(s.T, S_inv), s), 1.0)
    information[:, :] = total


def bound_std(information: np.ndarray) -> np.ndarray:
    """sqrt(diag I^-1) for one information (p, p) or a stack (..., p, p); inf while singular."""
    information = np.ascontiguousarray(information, dtype=float)
    p = information.shape[-1]
    out = np.full(information.shape[:-1], np.inf)
    if out.size:
        _bound_std(information.reshape(-1, p, p), out.reshape(-1, p))
    return out


@jit
def _bound_std(information, out):
    """out[i] = sqrt(diag information[i]^-1) where it has a Cholesky factor (each checkpoint of a run
    asks for one: as numpy and scipy calls it was a tenth of scoring the run)."""
    p = information.shape[1]
    L, L_inv, inverse = np.empty((p, p)), np.empty((p, p)), np.empty((p, p))
    for i in range(information.shape[0]):
        if cholesky_inverse(information[i], p, L, L_inv, inverse):
            for j in range(p):
                out[i, j] = np.sqrt(inverse[j, j])
