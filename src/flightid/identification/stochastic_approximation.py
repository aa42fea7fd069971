"""Stochastic approximation (Robbins-Monro), the paper's slow peer (docs/method.md section 7).

    qh(k) = qh(k-1) + Gamma_k C^T W (z - C qh(k-1)),   W = R^-1
    Gamma_k = (gain / p_row) diag(I_k)^-1,   I_k = diag(P0)^-1 + sum_{i<=k} diag(C_i^T W C_i)

I_k grows like k, so Gamma_k ~ 1/k (the Robbins-Monro conditions sum gamma = inf,
sum gamma^2 < inf). The diagonal normalisation by each parameter's own accumulated regressor
power makes the step scale-free (a parameter multiplying beta is not starved by one multiplying
p), and the prior information diag(P0)^-1 keeps the first steps finite when the first
regressors are noise only. p_row is the largest number of unknowns in one row: the eigenvalues
of Gamma_k C^T W C are then at most ``gain``, so the default gain = 1 is stable from the first
step. Convergence is slow along weakly excited combinations (the paper's finding: it is a
gradient method, not a Newton one like WLS or MV).

P is the covariance of this linear recursion under the WLS noise model (equation error
covariance R), propagated in Joseph form with the (non-optimal) gain K = gamma_k C^T W:
P = (I - K C) P (I - K C)^T + K R K^T.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flightid.errors import InputError
from flightid.identification.base import (
    RecursiveEstimator,
    information_weight,
    innovation_diagnostics,
    joseph_update,
)

__all__ = ["StochasticApproximation"]


class StochasticApproximation(RecursiveEstimator):
    """Stochastic approximation with gain Gamma_k = (gain / p_row) diag(I_k)^-1 ~ 1/k.

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
        Gives the weight W = R^-1 (sigma > 0 needed on rows with unknowns).
    gain : float, default 1.0
        In (0, 2) for a stable recursion.
    ell : int, default 1
    """

    method = "sa"
    default_ell = 1
    reads_input_noise_cross_covariance = False

    def __init__(self, *, structure, noise_std, gain: float = 1.0, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        if not 0 < gain < 2:
            raise InputError(f"`gain` is {gain!r}. Expected 0 < gain < 2.")
        self.gain = float(gain)
        self._step_scale = self.gain / max(1, int(structure.mask.sum(axis=1).max()))
        self.W = information_weight(structure, self.noise_var)

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "gain": self.gain}

    def _initial_state(self, q, P):
        return {"info": 1.0 / np.diag(P)}                        # I_0 = diag(P0)^-1

    def _step(self, estimate, pair):
        C, z = pair.C, pair.z
        CtW = C.T @ self.W                                        # C^T W      (p, n)
        info = estimate.state["info"] + np.einsum("pi,ip->p", CtW, C)   # I_k = I_k-1 + diag(C^T W C)
        gamma = self._step_scale / info                           # Gamma_k ~ 1/k
        K = gamma[:, None] * CtW                                  # K = Gamma_k C^T W
        nu = z - C @ estimate.q
        q = estimate.q + K @ nu                                   # qh += gamma_k C^T W nu
        P = joseph_update(estimate.P, K, C, self.R)               # covariance of the recursion
        S = C @ estimate.P @ C.T + self.R
        diagnostics = innovation_diagnostics(nu, np.linalg.inv(S)) | {"gamma": gamma}
        return self._new(estimate, q, P, diagnostics, {"info": info})
