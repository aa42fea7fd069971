"""Bias-compensated least squares (BCLS) with known noise: a modern remedy for noisy regressors.

Least squares with weight W = R^-1 solves (Phi_k) q = b_k with Phi_k = P0^-1 + sum C^T W C and
b_k = P0^-1 q0 + sum C^T W z. With y = x + eta the noise adds, in expectation per update
(docs/method.md sections 2, 4; C_eta = C(eta, 0), D_eta s = A_s eta):

    E{C^T W C} = S + H,           H = E{C_eta^T W C_eta}         (noise power N of eq. 18)
    E{C^T W z} = S q - g_s,       g_s = E{C_eta^T W D_eta s},  (g_s)_k = sigma_{c_k}^2 (W A_s)_{r_k c_k}

so the compensated normal equations are (Phi_k - k H) q = b_k + k g_s. With the recursive LS
pair (q_ls, P = Phi_k^-1) this is

    (I - k P H) q_bc = q_ls + k P g_s

solved after each RLS step (Joseph form, as WLS). H and g_s are constants (R known).
``estimate.q`` is q_bc; ``estimate.state["q_ls"]`` the plain LS estimate; ``estimate.P`` the LS
covariance Phi_k^-1 (the compensated covariance (Phi_k - k H)^-1 can be indefinite during the
transient, so it is not reported). A singular I - k P H raises :class:`BiasCompensationError`.
"""

from __future__ import annotations

import numpy as np

from flightid.errors import EstimatorError
from flightid.identification.base import (
    RecursiveEstimator,
    information_weight,
    innovation_diagnostics,
    regression_step,
)
from flightid.identification.noise import bias_vector, column_noise_weights, noise_information, unknown_noise_variances

__all__ = ["BiasCompensatedLeastSquares", "BiasCompensationError"]


class BiasCompensationError(EstimatorError):
    """The compensated normal matrix I - k P H is singular (noise power as large as the signal's)."""


class BiasCompensatedLeastSquares(RecursiveEstimator):
    """Recursive bias-compensated least squares with known noise covariance R.

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
        Known sigma (sigma > 0 needed on rows with unknowns).
    ell : int, default 1
    """

    method = "bcls"
    default_ell = 1
    reads_input_noise_cross_covariance = False

    def __init__(self, *, structure, noise_std, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        n = structure.n_states
        self.W = information_weight(structure, self.noise_var)
        self.H = noise_information(structure, self.W, column_noise_weights(structure, self.noise_var))
        self.g = bias_vector(structure, self.W, structure.theta_known[:, :n],
                             unknown_noise_variances(structure, self.noise_var))

    def _initial_state(self, q, P):
        return {"q_ls": q}

    def _step(self, estimate, pair):
        s = self.structure
        q_ls, P, nu, S_inv = regression_step(estimate.state["q_ls"], estimate.P, pair.C, pair.z, self.R)
        k = estimate.updates + 1
        lhs = np.eye(s.n_unknowns) - k * (P @ self.H)            # I - k P H
        rhs = q_ls + k * (P @ self.g)                             # q_ls + k P g_s
        try:
            q_bc = np.linalg.solve(lhs, rhs)
        except np.linalg.LinAlgError:
            raise BiasCompensationError(
                f"I - k P H is singular at update {k}: the noise power equals the signal power.") from None
        return self._new(estimate, q_bc, P, innovation_diagnostics(nu, S_inv), {"q_ls": q_ls})
