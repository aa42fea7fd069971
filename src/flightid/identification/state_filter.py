"""The state filter of eq. (24): a Kalman filter built on the identified Ah, Bh (Theorem 2).

    xh-      = Ah xh(k-1|k-1) + Bh u(k-1),       P- = Ah P Ah^T + Q
    Ks(k)    = P- (P- + R)^-1                     (the whole state is measured, H = I)
    xh(k|k)  = xh- + Ks(k) [y(k) - xh-]           (24)
    P(k|k)   = (I - Ks) P- (I - Ks)^T + Ks R Ks^T (Joseph form)

Q = diag(process_noise_std^2) stands for the model error of Ah, Bh (the plant (1) itself has no
process noise); with Q = 0 and consistent Ah, Bh the gain would go to zero. A channel reading NaN
or infinity (a dropout, a sensor the monitor found stuck) is left out of the update, which then
uses the others (H = the rows of I that were measured); with none left the filter only predicts.
With a ``gate`` the innovation is tested against its predicted covariance, nu^T S^-1 nu > gate
(chi-square with n degrees of freedom, kept when channels are missing, which makes it more
lenient then): such a measurement (a spike, a sensor fault) is rejected and counted, not absorbed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightid.compiled import (
    affine_into,
    cholesky_inverse,
    jit,
    plus,
    product,
    product_into,
    symmetric_part,
    symmetric_sum_into,
)
from flightid.errors import InputError
from flightid.identification.base import InnovationCovarianceError
from flightid.identification.structure import as_array, check_shape

__all__ = ["StateFilter", "StateEstimate"]


@dataclass(frozen=True, eq=False)
class StateEstimate:
    """x(k|k) (n,) and its covariance P (n, n); ``updates`` measurement updates (``partial`` of them
    with some channels missing), ``skipped`` predict-only steps (every channel missing),
    ``rejected`` measurements the gate refused.

    ``gain`` is the Ks(k) of the last step (n, n), zero when it only predicted: how much of the
    measurement noise of y(k) entered x(k|k) (a closed loop passes it on to its commands).
    """

    x: np.ndarray
    P: np.ndarray
    updates: int = 0
    skipped: int = 0
    rejected: int = 0
    gain: np.ndarray | None = None
    partial: int = 0


class StateFilter:
    """Kalman filter on identified matrices, eq. (24).

    Parameters
    ----------
    noise_std : array_like (n,)
        Measurement-noise sigma (R = diag(sigma^2)).
    process_noise_std : array_like (n,) or float, default 0.1 * noise_std
        sigma of the process noise standing for the model error of Ah, Bh.

    Examples
    --------
    >>> f = StateFilter(noise_std=[0.1])
    >>> s = f.update(f.initial(x0=[0.0]), A=[[0.9]], B=[[1.0]], u_previous=[1.0], y=[1.05])
    >>> round(float(s.x[0]), 3), s.updates
    (1.023, 1)
    """

    def __init__(self, *, noise_std, process_noise_std=None):
        sigma = np.atleast_1d(np.asarray(noise_std, dtype=float))
        if sigma.ndim != 1 or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise InputError(f"`noise_std` must be a finite (n,) array >= 0, got {sigma.tolist()}.")
        n = sigma.size
        w = 0.1 * sigma if process_noise_std is None else np.asarray(process_noise_std, dtype=float)
        if w.ndim == 0:
            w = np.full(n, float(w))
        check_shape(w, "process_noise_std", (n,))
        self.n = n
        self.noise_std, self.process_noise_std = sigma, w
        self.R, self.Q = np.diag(sigma**2), np.diag(w**2)

    def initial(self, x0=None, P0=None) -> StateEstimate:
        """x0 (n,) default zeros; P0 (n, n) or float, default R (as if x0 were a measurement)."""
        n = self.n
        x = np.zeros(n) if x0 is None else as_array(x0, "x0", (n,), finite=True).copy()
        if P0 is None:
            P = self.R.copy()
        elif np.ndim(P0) == 0:
            P = float(P0) * np.eye(n)
        else:
            P = as_array(P0, "P0", (n, n), finite=True).copy()
        return StateEstimate(x=x, P=P)

    def update(self, state: StateEstimate, *, A, B, u_previous, y, gate: float | None = None,
               check_inputs: bool = True) -> StateEstimate:
        """One step of eq. (24): predict with (A, B, u(k-1)), correct with y(k); returns a new value.

        ``gate``: reject y(k) (predict only, ``rejected`` + 1) when its normalised innovation
        squared exceeds it; None accepts every finite measurement. ``check_inputs=False`` skips
        the shape and finiteness checks, for callers whose contiguous float arrays are right by
        construction (the closed loop, every sample).
        """
        n = self.n
        if check_inputs:
            A = as_array(A, "A", (n, n), finite=True)
            B = as_array(B, "B", (n, "m"), finite=True)
            u_previous = as_array(u_previous, "u_previous", (B.shape[1],), finite=True)
            y = as_array(y, "y", (n,))
            A, B = np.ascontiguousarray(A), np.ascontiguousarray(B)
        x, P, K = np.empty(n), np.empty((n, n)), np.empty((n, n))
        outcome = _filter_step(state.x, state.P, A, B, u_previous, y, self.Q, self.R,
                               math.inf if gate is None else float(gate), x, P, K)
        updates, skipped, rejected, partial = state.updates, state.skipped, state.rejected, state.partial
        if outcome == UPDATED:
            return StateEstimate(x, P, updates + 1, skipped, rejected, K, partial)
        if outcome == PARTIAL:
            return StateEstimate(x, P, updates + 1, skipped, rejected, K, partial + 1)
        if outcome == SKIPPED:
            return StateEstimate(x, P, updates, skipped + 1, rejected, K, partial)
        if outcome == REJECTED:
            return StateEstimate(x, P, updates, skipped, rejected + 1, K, partial)
        raise InnovationCovarianceError(
            f"The state filter's innovation covariance P- + R is not positive definite (Cholesky failed); "
            f"its diagonal is {np.diag(P + self.R).tolist()}.")


#: Outcomes of :func:`_filter_step`.
UPDATED, SKIPPED, REJECTED, NOT_POSITIVE_DEFINITE, PARTIAL = 0, 1, 2, 3, 4


@jit
def _filter_step(x, P, A, B, u, y, Q, R, gate, x_out, P_out, K_out):
    """The outcome of one step of eq. (24), its x, P and Ks written into the caller's x_out,
    P_out and K_out (Ks zero when the step only predicted or the gate rejected y).

    Compiled when numba is available, as loops on one scratch block: the closed loop calls it
    every sample, right after JSBSim's steps have left the caches cold, where numba's small BLAS
    and LAPACK calls, and a fresh array per product, cost several times the arithmetic (and a
    compiled call hands back each array it returns at about 1.5 us). Every entry is summed in the
    order of :func:`flightid.compiled.product`, so the figures are those of the products written
    out as matrices.
    """
    n = x.shape[0]
    work, vectors = np.empty((6, n, n)), np.empty((2, n))
    AP, P_pred, S, L, L_inv, S_inv = work[0], work[1], work[2], work[3], work[4], work[5]
    innovation, weighted = vectors[0], vectors[1]
    affine_into(A, x, B, u, x_out)                                        # xh- = Ah xh + Bh u(k-1)
    product_into(A, P, AP)                                                # P- = Ah P Ah^T + Q
    product_into(AP, A.T, S)
    symmetric_sum_into(S, Q, P_pred)
    if not math.isfinite(y.sum()):                                        # a channel missing
        outcome, x_new, P_new, K = _partial_update(x_out.copy(), P_pred, y, R, gate)
        x_out[:] = x_new
        P_out[:, :] = P_new
        K_out[:, :] = K
        return outcome
    P_out[:, :] = P_pred
    K_out[:, :] = 0.0
    for i in range(n):
        for j in range(n):
            S[i, j] = P_pred[i, j] + R[i, j]
    if not cholesky_inverse(S, n, L, L_inv, S_inv):                       # (P- + R)^-1
        return NOT_POSITIVE_DEFINITE
    for i in range(n):
        innovation[i] = y[i] - x_out[i]
    for j in range(n):
        total = 0.0
        for l in range(n):
            total += innovation[l] * S_inv[l, j]
        weighted[j] = total
    nis = 0.0
    for j in range(n):
        nis += weighted[j] * innovation[j]
    if nis > gate:                                                        # normalised innovation squared
        return REJECTED
    K = K_out
    product_into(P_pred, S_inv, K)                                        # Ks = P- (P- + R)^-1
    I_K = S                                                               # (S is spent)
    for i in range(n):
        for j in range(n):
            I_K[i, j] = (1.0 if i == j else 0.0) + -1.0 * K[i, j]
    product_into(I_K, P_pred, AP)                                         # Joseph form
    product_into(AP, I_K.T, L)
    product_into(K, R, AP)
    product_into(AP, K.T, L_inv)
    symmetric_sum_into(L, L_inv, P_out)
    for i in range(n):
        total = 0.0
        for l in range(n):
            total += K[i, l] * innovation[l]
        x_out[i] += total                                                 # (24)
    return UPDATED


@jit
def _partial_update(x_pred, P_pred, y, R, gate):
    """(outcome, x, P, Ks) of the update of eq. (24) with some channels missing (H = the measured
    rows of I; Ks zero when none is measured: the step only predicts)."""
    n = x_pred.shape[0]
    gain = np.zeros((n, n))
    measured = np.empty(n, dtype=np.int64)                                # channels with a reading
    d = 0
    for i in range(n):
        if math.isfinite(y[i]):
            measured[d] = i
            d += 1
    if d == 0:                                                            # nothing measured: predict only
        return SKIPPED, x_pred, P_pred, gain
    H = np.zeros((d, n))                                                  # the measured rows of I
    for j in range(d):
        H[j, measured[j]] = 1.0
    S_inv, L, L_inv = np.empty((d, d)), np.empty((d, d)), np.empty((d, d))
    R_d = product(product(H, R), H.T)
    if not cholesky_inverse(plus(product(product(H, P_pred), H.T), R_d, 1.0), d, L, L_inv, S_inv):   # (H P- H^T + R)^-1
        return NOT_POSITIVE_DEFINITE, x_pred, P_pred, gain
    innovation = np.empty((d, 1))
    for j in range(d):
        innovation[j, 0] = y[measured[j]] - x_pred[measured[j]]
    if product(product(innovation.T, S_inv), innovation)[0, 0] > gate:   # normalised innovation squared
        return REJECTED, x_pred, P_pred, gain
    K = product(product(P_pred, H.T), S_inv)                              # Ks = P- H^T (H P- H^T + R)^-1
    I_KH = plus(np.eye(n), product(K, H), -1.0)
    P_new = plus(product(product(I_KH, P_pred), I_KH.T), product(product(K, R_d), K.T), 1.0)   # Joseph form
    correction = product(K, innovation)
    for i in range(n):
        x_pred[i] += correction[i, 0]                                     # (24)
    for j in range(d):
        for i in range(n):
            gain[i, measured[j]] = K[i, j]
    return PARTIAL, x_pred, symmetric_part(P_new), gain
