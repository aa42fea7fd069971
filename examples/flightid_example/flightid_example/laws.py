"""A fixed-gain model-following law designed once, before the flight, on the start model (docs/extending.md)."""

from __future__ import annotations

import numpy as np

from flightid.control.base import LawCommand, LawGains
from flightid.control.lqr import bryson_input_weight, lqr_gain


class FixedGainLaw:
    """Model following with gains designed once on the start (trim) model; the estimates are not used.

    u = F_x x_m + F_u u_m + K (x_m - x_p), with [F_x F_u] the least-squares solution of
    B [F_x F_u] = [A_m - A, B_m] and K a discrete LQR gain of (A, B): the adaptive law's form
    (docs/method.md section 8) without the adaptation, a baseline for it.

    Parameters
    ----------
    reference : ReferenceModel
        The model to follow (given by the loop).
    input_limits_rad : array_like (m,)
        Symmetric surface limits, rad (given by the loop).
    A_start, B_start : ndarray
        The start model's discrete A (n, n) and B (n, m) (given by the loop).
    error_scale_deg : sequence of float, default (10, 5, 2, 10)
        The largest following errors taken as acceptable, p, r deg/s and beta, phi deg: the LQR
        state weight is diag(1 / error^2) in rad (Bryson's rule).
    """

    def __init__(self, *, reference, input_limits_rad, A_start, B_start, error_scale_deg=(10.0, 5.0, 2.0, 10.0)):
        A, B = np.asarray(A_start, dtype=float), np.asarray(B_start, dtype=float)
        feedforward = np.linalg.lstsq(B, np.hstack([reference.A - A, reference.B]), rcond=None)[0]
        n_states = A.shape[0]
        feedback = lqr_gain(A, B, Q=np.diag(np.radians(error_scale_deg) ** -2.0),
                            R=bryson_input_weight(input_limits_rad, B.shape[1]))
        self.input_limits_rad = np.asarray(input_limits_rad, dtype=float)
        self.gains = LawGains(feedback=feedback, parameters={"F_x": feedforward[:, :n_states],
                                                             "F_u": feedforward[:, n_states:]})

    def adapt(self, *, A_hat, B_hat, previous=None) -> LawGains:
        """The gains designed on the start model, whatever the estimate."""
        return self.gains

    def command(self, gains, *, x_plant, x_model, u_model, excitation=None, check_inputs=True) -> LawCommand:
        """u = F_x x_m + F_u u_m + K (x_m - x_p) (+ excitation), clipped to the surface limits."""
        u = (gains.parameters["F_x"] @ x_model + gains.parameters["F_u"] @ u_model
             + gains.feedback @ (np.asarray(x_model) - x_plant))
        if excitation is not None:
            u = u + excitation
        return LawCommand.clipped(u, input_limits_rad=self.input_limits_rad)
