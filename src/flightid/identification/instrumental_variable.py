"""Recursive instrumental variables (IV) with instruments from delayed measurements.

The regressor C(y(k), u(k)) is correlated with the equation error e(k) = eta(k+1) - A eta(k)
through eta(k). The instrument Z(k) = C(y(k - ell), u(k)) uses the measured state of the previous
identified pair (ell samples earlier): correlated with x(k) through the dynamics, independent of
eta(k) and eta(k+1). The weighted IV normal equations (P0^-1 + sum Z^T W C) q = P0^-1 q0 +
sum Z^T W z, W = R^-1, are solved recursively (Woodbury):

    K = P Z^T [R + C P Z^T]^-1,   q += K (z - C q),   P_iv = P_iv - K C P_iv   (P_iv not symmetric)

``estimate.P`` is the symmetric covariance P_iv (P0^-1 + sum Z^T W Z) P_iv^T (the IV asymptotic
covariance when the equation error covariance is R; equal to P0 at the start); P_iv and the
instrument travel in ``estimate.state``. The first pair has no delayed measurement and takes a
plain least-squares step (Z = C). A singular R + C P Z^T raises
:class:`~flightid.identification.base.InnovationCovarianceError`.
"""

from __future__ import annotations

import numpy as np

from flightid.arrays import read_only
from flightid.identification.base import (
    InnovationCovarianceError,
    RecursiveEstimator,
    information_weight,
    innovation_diagnostics,
)
from flightid.identification.structure import regressor

__all__ = ["InstrumentalVariable"]


class InstrumentalVariable(RecursiveEstimator):
    """Recursive instrumental variables, instruments C(y(k - ell), u(k)).

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
        sigma > 0 on rows with unknowns (weight R^-1).
    ell : int, default 1
    """

    method = "iv"
    default_ell = 1
    reads_input_noise_cross_covariance = False

    def __init__(self, *, structure, noise_std, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        self.W = information_weight(structure, self.noise_var)

    def _initial_state(self, q, P):
        return {"P_iv": P, "info_zz": np.linalg.inv(P), "y_delayed": None, "P": P}

    def _step(self, estimate, pair):
        s = self.structure
        n = s.n_states
        st = estimate.state
        phi, C, z = pair.phi, pair.C, pair.z
        Z = C if st["y_delayed"] is None else regressor(s, np.concatenate((st["y_delayed"], phi[n:])))
        P_iv = st["P_iv"]
        if estimate.P is not st["P"]:
            # The caller widened P (a detected change) or reset it: the gain matrix takes the change.
            P_iv = P_iv + (estimate.P - st["P"])
        PZt = P_iv @ Z.T                                          # P Z^T        (p, n)
        G = self.R + C @ PZt                                      # R + C P Z^T  (n, n)
        try:
            K = np.linalg.solve(G.T, PZt.T).T                     # K = P Z^T G^-1
            G_inv = np.linalg.inv(G)
        except np.linalg.LinAlgError:
            raise InnovationCovarianceError(
                f"R + C P Z^T is singular (diagonal {np.diag(G).tolist()}): lost excitation or bad input.") from None
        nu = z - C @ estimate.q
        q = estimate.q + K @ nu                                   # q += K (z - C q)
        P_iv = P_iv - K @ (C @ P_iv)                              # (P0^-1 + sum Z^T W C)^-1
        info_zz = st["info_zz"] + Z.T @ self.W @ Z                # P0^-1 + sum Z^T W Z
        P = P_iv @ info_zz @ P_iv.T
        P = read_only(0.5 * (P + P.T))
        diagnostics = innovation_diagnostics(nu, 0.5 * (G_inv + G_inv.T))
        state = {"P_iv": P_iv, "info_zz": info_zz, "y_delayed": phi[:n], "P": P}
        return self._new(estimate, q, P, diagnostics, state)
