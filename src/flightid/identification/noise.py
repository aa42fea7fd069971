"""Noise moments of the regression z = C q + e (docs/method.md sections 2-4) and on-line noise estimation.

With y = x + eta, eta ~ N(0, R), R = diag(sigma^2), the regressor noise is C_eta = C(eta(k), 0)
(input columns carry no noise) and the equation error is e(k) = eta(k+1) - A eta(k). For the
unknown entries k, k' (rows r_k, columns c_k):

    E{C_eta X C_eta^T}_il = sum_{k,k'} [r_k = i][r_k' = l][c_k = c_k' < n] sigma_{c_k}^2 X_kk'

which is ``weighted_noise_covariance``: omega of eq. (13b) when X is the second moment of q.
The bias terms of section 4 need only

    g_k = sigma_{c_k}^2 (W A)_{r_k c_k}      (state columns; 0 for input columns)

``bias_vector``: with A the unknown part of A it is H q of eq. (21), H = E{C_eta^T W C_eta};
with the full A it is the exact-R_omega correction of docs/method.md section 4; with the known part of A
it is the cross term E{C_eta^T W D_eta s} that bias-compensated least squares adds back. In a
closed loop the input regressors carry the noise too, through the feedback; ``bias_vector``
takes that cross-covariance and extends g to the input columns (docs/closed_loop_bias.md).
All kernels broadcast over leading (batch) axes.
"""

from __future__ import annotations

import numpy as np

from flightid.identification.structure import ParameterStructure

__all__ = [
    "column_noise_weights",
    "weighted_noise_covariance",
    "noise_information",
    "unknown_noise_variances",
    "bias_vector",
    "estimate_noise_variances",
]


def column_noise_weights(structure: ParameterStructure, noise_var: np.ndarray) -> np.ndarray:
    """(p, p) matrix [c_k = c_k' < n] sigma_{c_k}^2: E{eta_{c_k} eta_{c_k'}} of two unknowns' regressors."""
    return structure.same_state_col * unknown_noise_variances(structure, noise_var)[..., :, None]


def weighted_noise_covariance(structure: ParameterStructure, X: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """E{C_eta X C_eta^T} (n, n) for a (p, p) X (eq. 13b with X = E{q q^T}); ``weights`` from
    :func:`column_noise_weights`."""
    E = structure.row_onehot                  # E_r (n, p): unknown k lives in row r_k
    return E @ (weights * X) @ E.T


def noise_information(structure: ParameterStructure, W: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """H = E{C_eta^T W C_eta} (p, p) (section 5): H_kk' = W_{r_k r_k'} [c_k = c_k'] sigma_{c_k}^2."""
    E = structure.row_onehot
    return (E.T @ W @ E) * weights


def unknown_noise_variances(structure: ParameterStructure, noise_var: np.ndarray) -> np.ndarray:
    """(p,) sigma_{c_k}^2 for state-column unknowns, 0 for input-column ones."""
    s = structure
    return np.where(s.is_state_col, noise_var[..., np.minimum(s.cols, s.n_states - 1)], 0.0)


def bias_vector(structure: ParameterStructure, W: np.ndarray, A: np.ndarray, unknown_var: np.ndarray,
                input_cross_covariance: np.ndarray | None = None) -> np.ndarray:
    """g (p,): g_k = sigma_{c_k}^2 (W A)_{r_k c_k} on state columns; ``unknown_var`` from
    :func:`unknown_noise_variances`.

    On input columns g_k = (W A Sigma_u^T)_{r_k, c_k - n} with ``input_cross_covariance``
    Sigma_u = E{u(k) eta(k)^T} (..., m, n): in a closed loop the command is made from the
    measured state, so u(k) carries eta(k) and the input regressors are correlated with the
    equation error (docs/closed_loop_bias.md); None (open loop) means zero there.
    """
    n = structure.n_states
    WA = W @ A                                 # (n, n)
    g = unknown_var * np.take(WA.reshape(WA.shape[:-2] + (n * n,)), structure.own_flat, axis=-1)
    if input_cross_covariance is None:
        return g
    WAS = WA @ np.swapaxes(input_cross_covariance, -1, -2)          # W A Sigma_u^T   (n, m)
    m = WAS.shape[-1]
    inputs = ~structure.is_state_col
    flat = structure.rows * m + np.maximum(structure.cols - n, 0)
    return g + np.where(inputs, np.take(WAS.reshape(WAS.shape[:-2] + (n * m,)), flat, axis=-1), 0.0)


def estimate_noise_variances(design: np.ndarray, moment: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Solve design @ sigma^2 = moment for the noise variances, clipped below at ``floor``.

    With the full state measured, the equation error of row i has variance
    E{e_i^2} = sigma_i^2 + sum_j E{a_ij^2} sigma_j^2, linear in sigma^2: design = I + E{A o A}
    (averaged over the updates) and moment = the average of nu_i^2 - (C M C^T)_ii, the innovation
    squared less its parameter-error part.
    """
    try:
        var = np.linalg.solve(design, moment[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return floor
    return np.maximum(var, floor)
