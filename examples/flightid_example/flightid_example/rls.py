"""Recursive least squares with exponential forgetting, as a flightid identifier (docs/extending.md)."""

from __future__ import annotations

from typing import Any

from flightid.errors import InputError
from flightid.identification.base import RecursiveEstimator, innovation_diagnostics, spd_inverse


class ForgettingRLS(RecursiveEstimator):
    """Recursive least squares with exponential forgetting, weight R^-1.

    Minimises sum_k lambda^(N-k) ||z(k) - C(k) q||^2 weighted by R^-1: old pairs fade, so the
    estimate follows an aircraft that changes, at the price of more scatter.

    Parameters
    ----------
    structure : ParameterStructure
        Which entries of [A B] are unknown.
    noise_std : array_like (n,) or float
        Standard deviations of the measurement noise, rad/s and rad; the weight is R^-1 = diag(sigma^-2).
    forgetting : float, default 0.995
        Forgetting factor lambda in (0, 1]; 1 is ordinary least squares.
    ell : int, optional
        Identification period, samples (default 1: every pair).
    """

    method = "rls_forgetting"
    default_ell = 1

    def __init__(self, *, structure, noise_std, forgetting: float = 0.995, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        if not 0.0 < forgetting <= 1.0:
            raise InputError(f"`forgetting` is {forgetting!r}; expected 0 < forgetting <= 1")
        self.forgetting = float(forgetting)

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "forgetting": self.forgetting}

    def _step(self, estimate, pair):
        C, M = pair.C, estimate.P / self.forgetting      # M: the covariance the old pairs fade to
        S_inv = spd_inverse(C @ M @ C.T + self.R)        # innovation covariance, inverted by Cholesky
        K = M @ C.T @ S_inv                              # gain
        innovation = pair.z - C @ estimate.q
        q = estimate.q + K @ innovation
        P = M - K @ C @ M
        return self._new(estimate, q, 0.5 * (P + P.T), innovation_diagnostics(innovation, S_inv))
