"""Extended Kalman filter on the augmented state [x; q] (the paper's main peer, docs/method.md section 7).

The unknown parameters are appended to the state and the joint model is linearised about the
current estimate:

    x(k+1) = Theta(q) [x(k); u(k)] + w,   w ~ N(0, Q_x)
    q(k+1) = q(k) + v,                    v ~ N(0, Q_q)
    y(k+1) = x(k+1) + eta,                eta ~ N(0, R)

    F = [[A(qh), C(xh, u)], [0, I]]        (d/dx and d/dq of Theta(q) [x; u]; C as in eq. 3)
    xa- = [Theta(qh) [xh; u]; qh],  P- = F P F^T + diag(Q_x, Q_q)
    K = P- H^T (H P- H^T + R)^-1, H = [I 0];  xa = xa- + K (y(k+1) - xh-);  P Joseph form

The measurement update is the shared regression step with C = H and z = y(k+1).

Tuning (documented defaults): ``state_process_std`` sigma_w per state, default
``state_process_fraction`` (1.0) times noise_std. The process noise stands for what the linear
model (1) does not explain. With sigma_w near 0 the filter trusts its model over the whole
flight, an output-error estimator: on an exactly linear plant that is close to maximum
likelihood, but on the nonlinear aircraft it settled 25 % from the reachable model and predicted
fresh manoeuvres worse than the trim model on roll rate. With sigma_w equal to the measurement
noise (a filter-error estimator) its parameters come within 3 % of the reachable model on JSBSim
and its model predicts fresh manoeuvres better than the trim model from 20 s on, at the price of
about a point of fit on the linear plant (docs/prediction.md). ``parameter_process_noise``
Q_q (p, p) or (p,), default 0 (constant parameters). The state block starts at x = y(k) of the
first pair with covariance R + Q_x, uncorrelated with q.

The EKF needs consecutive pairs (ell = 1, the default). The state estimate travels in
``estimate.state`` (``x``, ``P_joint``, ``y_last``); when a pair does not continue the previous
one (its y is not the previous y_next), the state block is re-initialised from that y.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flightid.arrays import read_only
from flightid.errors import InputError
from flightid.identification.base import RecursiveEstimator, innovation_diagnostics, regression_step
from flightid.identification.structure import check_shape, regressor, state_matrix, theta_from

__all__ = ["DEFAULT_STATE_PROCESS_FRACTION", "ExtendedKalman"]

#: The state process noise sigma_w as a fraction of the measurement noise sigma, by default.
DEFAULT_STATE_PROCESS_FRACTION = 1.0


class ExtendedKalman(RecursiveEstimator):
    """Extended Kalman filter on [x; q], processing every sample (ell = 1).

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
    state_process_std : array_like (n,) or float, optional
        sigma_w of the state process noise; default ``state_process_fraction * noise_std``.
    state_process_fraction : float, default 1.0
        sigma_w as a fraction of the measurement noise's sigma (when ``state_process_std`` is not given).
    parameter_process_noise : array_like (p, p) or (p,), optional
        Q_q of the parameter random walk; default 0.
    ell : int, default 1
    """

    method = "ekf"
    default_ell = 1
    filters_every_sample = True

    def __init__(self, *, structure, noise_std, state_process_std=None,
                 state_process_fraction: float = DEFAULT_STATE_PROCESS_FRACTION, parameter_process_noise=None,
                 ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        n, p = structure.n_states, structure.n_unknowns
        if not (np.isfinite(state_process_fraction) and state_process_fraction >= 0):
            raise InputError(f"`state_process_fraction` is {state_process_fraction!r}. Expected a number >= 0.")
        w = (float(state_process_fraction) * self.noise_std if state_process_std is None
             else np.asarray(state_process_std, float))
        if w.ndim == 0:
            w = np.full(n, float(w))
        check_shape(w, "state_process_std", (n,))
        Qq = np.zeros((p, p)) if parameter_process_noise is None else np.asarray(parameter_process_noise, float)
        if Qq.ndim == 1:
            check_shape(Qq, "parameter_process_noise", (p,))
            Qq = np.diag(Qq)
        check_shape(Qq, "parameter_process_noise", (p, p))
        self.state_process_std = w
        self.Q_joint = np.zeros((n + p, n + p))
        self.Q_joint[:n, :n] = np.diag(w**2)
        self.Q_joint[n:, n:] = Qq
        self._H = np.hstack([np.eye(n), np.zeros((n, p))])      # y = [I 0] [x; q] + eta
        self._eye_p = np.eye(p)

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "state_process_std": self.state_process_std.tolist(),
                "parameter_random_walk": bool(np.any(self.Q_joint[self.structure.n_states:]))}

    def _initial_state(self, q, P):
        return {"x": None, "P_joint": None, "y_last": None, "P_q": None}

    def _step(self, estimate, pair):
        s = self.structure
        n = s.n_states
        st = estimate.state
        y, u, y_next = pair.phi[:n], pair.phi[n:], pair.y_next
        q = estimate.q
        if st["x"] is None or not np.array_equal(st["y_last"], y):
            # (Re)start the state block from the measurement, uncorrelated with q.
            x = y
            Pj = np.zeros_like(self.Q_joint)
            Pj[:n, :n] = self.R + self.Q_joint[:n, :n]
            Pj[n:, n:] = estimate.P
        else:
            x, Pj = st["x"], st["P_joint"]
            if estimate.P is not st["P_q"]:
                # The caller changed P (widened it after a detected change, or reset it after a
                # fault): the joint covariance's parameter block takes the change.
                Pj = Pj.copy()
                Pj[n:, n:] += estimate.P - st["P_q"]
        xu = np.concatenate((x, u))
        F = np.zeros_like(Pj)
        F[:n, :n] = state_matrix(s, q)                           # d(Theta phi)/dx = A(qh)
        F[:n, n:] = regressor(s, xu)                             # d(Theta phi)/dq = C(xh, u)
        F[n:, n:] = self._eye_p
        x_pred = theta_from(s, q) @ xu                           # xh- = Theta(qh) [xh; u]
        P_pred = F @ Pj @ F.T + self.Q_joint                     # P- = F P F^T + Q
        xa, Pj_new, nu, S_inv = regression_step(np.concatenate((x_pred, q)), P_pred, self._H, y_next, self.R)
        P_q = read_only(Pj_new[n:, n:].copy())
        state = {"x": xa[:n], "P_joint": Pj_new, "y_last": y_next, "P_q": P_q}
        return self._new(estimate, xa[n:], P_q, innovation_diagnostics(nu, S_inv), state)
