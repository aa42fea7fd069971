"""Recursive weighted least squares (WLS), the paper's main peer (docs/method.md section 7).

It treats the regression z = C q + e as if the regressor were exact and the equation error had
covariance R (the measurement noise alone): weight R^-1, no omega, no bias term. It therefore
ignores the regressor noise C_eta and is biased at low signal-to-noise ratio (eqs. 17, 18).
With a forgetting factor lambda (0 < lambda <= 1) it minimises
sum_k lambda^(N-k) ||z(k) - C(k) q||^2_{R^-1}:

    K = P C^T [lambda R + C P C^T]^-1
    P = [(I - K C) P (I - K C)^T + K lambda R K^T] / lambda       (Joseph form)

which is the shared regression step with M = P / lambda and R_w = R.
With a very large P0 the recursion equals batch weighted least squares.
"""

from __future__ import annotations

from typing import Any

from flightid.errors import InputError
from flightid.identification.base import RecursiveEstimator, innovation_diagnostics, regression_step

__all__ = ["WeightedLeastSquares"]


class WeightedLeastSquares(RecursiveEstimator):
    """Recursive weighted least squares with weight R^-1 and optional forgetting.

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
        sigma of the measurement noise; the assumed equation-error covariance is R = diag(sigma^2).
    forgetting : float, default 1.0
        Forgetting factor lambda in (0, 1]; 1 = no forgetting.
    ell : int, default 1
        Identification period (WLS may use every consecutive pair).
    """

    method = "wls"
    default_ell = 1
    reads_input_noise_cross_covariance = False

    def __init__(self, *, structure, noise_std, forgetting: float = 1.0, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        if not 0.0 < forgetting <= 1.0:
            raise InputError(f"`forgetting` is {forgetting!r}. Expected 0 < forgetting <= 1.")
        self.forgetting = float(forgetting)

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "forgetting": self.forgetting}

    def _step(self, estimate, pair):
        M = estimate.P if self.forgetting == 1.0 else estimate.P / self.forgetting
        q_new, P_new, nu, S_inv = regression_step(estimate.q, M, pair.C, pair.z, self.R)
        return self._new(estimate, q_new, P_new, innovation_diagnostics(nu, S_inv))
