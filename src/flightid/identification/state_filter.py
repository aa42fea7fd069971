"""The state filter of the state-parameter scheme (paper eq. 24, Theorem 2).

A Kalman filter built on the identified ``Ah``, ``Bh``::

    xh(k|k-1) = Ah xh(k-1|k-1) + Bh u(k-1)                      prediction
    M(k)      = Ah P(k-1) Ah^T + Q
    Ks(k)     = M(k) [M(k) + R]^-1                              the whole state is measured (eq. 2)
    xh(k|k)   = xh(k|k-1) + Ks(k) [y(k) - xh(k|k-1)]            eq. 24
    P(k)      = (I - Ks) M (I - Ks)^T + Ks R Ks^T               Joseph form: stays symmetric PD
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flightid.identification.structure import as_array


@dataclass(frozen=True)
class StateEstimate:
    """Filtered state ``x`` (n,) and its covariance ``P`` (n, n); ``skipped`` counts measurements not used."""

    x: np.ndarray
    P: np.ndarray
    skipped: int = 0


class StateFilter:
    """Kalman filter on the latest identified model (eq. 24).

    Parameters
    ----------
    noise_std : array_like (n,)
        Measurement noise standard deviations (R = diag(noise_std^2), eq. 2).
    process_noise_std : array_like (n,)
        Standard deviations of the model error per sample (Q = diag). The identified model is
        wrong early on (estimates start at 50 %), so Q should not be zero: it keeps the filter
        listening to the measurements while the parameters converge.
    """

    def __init__(self, *, noise_std, process_noise_std) -> None:
        n = np.size(noise_std)
        self.R = np.diag(as_array(noise_std, "noise_std", (n,), finite=True) ** 2)
        self.Q = np.diag(as_array(process_noise_std, "process_noise_std", (n,), finite=True) ** 2)

    def initial(self, *, x0, P0=None) -> StateEstimate:
        """Start from ``x0`` (the first measurement, say) with covariance ``P0`` (default R)."""
        x0 = as_array(x0, "x0", (self.R.shape[0],), finite=True)
        return StateEstimate(x=x0, P=self.R.copy() if P0 is None else as_array(P0, "P0", self.R.shape, finite=True))

    def update(self, state: StateEstimate, *, A, B, u_previous, y) -> StateEstimate:
        """One predict-correct step; a non-finite measurement is skipped (prediction only) and counted."""
        x_predicted = A @ state.x + B @ np.asarray(u_previous, dtype=float)
        M = A @ state.P @ A.T + self.Q
        y = np.asarray(y, dtype=float)
        if not np.all(np.isfinite(y)):
            return StateEstimate(x=x_predicted, P=M, skipped=state.skipped + 1)
        S = M + self.R
        # Ks = M S^-1, from a Cholesky solve (S is symmetric positive definite).
        gain = scipy.linalg.cho_solve(scipy.linalg.cho_factor(S), M).T
        x = x_predicted + gain @ (y - x_predicted)
        I_K = np.eye(len(x)) - gain
        P = I_K @ M @ I_K.T + gain @ self.R @ gain.T
        return StateEstimate(x=x, P=0.5 * (P + P.T), skipped=state.skipped)
