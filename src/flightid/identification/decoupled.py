"""The decoupled (alternating) state and parameter estimator, the paper's fourth peer.

The paper names it among the methods it compares with (section 1) and calls it highly
inaccurate. Each sample, the two halves take turns:

    parameters   z = y(k+1) - D(xh(k), u(k)) s,   C = C(xh(k), u(k))          (eqs. 3, 7 with xh for y)
                 R_w = R + Ah Px(k) Ah^T + Q_x                                  the regressor's own error
                 K = P C^T [C P C^T + R_w]^-1,  qh += K (z - C qh),  P Joseph form
    state        xh- = Ah xh(k) + Bh u(k),  Px- = Ah Px Ah^T + Q_x               on the new (Ah, Bh)
                 xh(k+1) = xh- + Px- (Px- + R)^-1 (y(k+1) - xh-)                 (24)

The parameter half regresses on the state filter's estimate xh(k) in place of the measurement
y(k) (a regressor with less noise, but one the parameter estimate itself has shaped), and the
state half filters on the parameter estimate. Unlike the EKF on [x; q] the two halves ignore
their cross-covariance, which is what makes the scheme cheap and, by the paper's account,
inaccurate; the study measures how much.

The state filter's process noise Q_x = diag(state_process_std^2) (default 0.1 of the noise
sigma) stands for the model error. The state estimate travels in ``estimate.state`` (``x``,
``P_x``, ``y_last``); a pair that does not continue the previous one restarts it from y(k).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flightid.identification.base import RecursiveEstimator, innovation_diagnostics, regression_step, spd_inverse
from flightid.identification.structure import check_shape, regression_terms

__all__ = ["Decoupled"]

#: The state filter's process noise sigma as a fraction of the measurement noise sigma, by default.
DEFAULT_STATE_PROCESS_FRACTION = 0.1


class Decoupled(RecursiveEstimator):
    """Alternating state and parameter estimation on every sample (ell = 1).

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
    state_process_std : array_like (n,) or float, optional
        sigma of the state filter's process noise; default 0.1 * noise_std.
    ell : int, default 1
    """

    method = "decoupled"
    default_ell = 1
    reads_input_noise_cross_covariance = False
    filters_every_sample = True

    def __init__(self, *, structure, noise_std, state_process_std=None, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        n = structure.n_states
        w = (DEFAULT_STATE_PROCESS_FRACTION * self.noise_std if state_process_std is None
             else np.asarray(state_process_std, dtype=float))
        if w.ndim == 0:
            w = np.full(n, float(w))
        check_shape(w, "state_process_std", (n,))
        self.state_process_std = w
        self.Q_x = np.diag(w**2)

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "state_process_std": self.state_process_std.tolist()}

    def _initial_state(self, q, P):
        return {"x": None, "P_x": None, "y_last": None}

    def _step(self, estimate, pair):
        s = self.structure
        n = s.n_states
        st = estimate.state
        y, u, y_next = pair.phi[:n], pair.phi[n:], pair.y_next
        if st["x"] is None or not np.array_equal(st["y_last"], y):
            x, P_x = y, self.R.copy()                            # (re)start from the measurement
        else:
            x, P_x = st["x"], st["P_x"]
        A = estimate.A
        # Parameters, on the state estimate as regressor: its error enters through A.
        C, z = regression_terms(s, np.concatenate((x, u)), y_next)
        R_w = self.R + A @ P_x @ A.T + self.Q_x
        q, P, nu, S_inv = regression_step(estimate.q, estimate.P, C, z, R_w)
        # State, on the new parameters: eq. (24).
        new = self._new(estimate, q, P, innovation_diagnostics(nu, S_inv))
        A, B = new.A, new.B
        x_pred = A @ x + B @ u
        P_pred = A @ P_x @ A.T + self.Q_x
        gain = P_pred @ spd_inverse(P_pred + self.R, what="state filter's innovation covariance")
        I_K = np.eye(n) - gain
        state = {"x": x_pred + gain @ (y_next - x_pred),
                 "P_x": I_K @ P_pred @ I_K.T + gain @ self.R @ gain.T, "y_last": y_next}
        return self._new(estimate, q, P, new.diagnostics, state)
