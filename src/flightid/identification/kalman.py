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

Tuning (documented defaults). The state process noise Q_x stands for what the linear model (1)
does not explain. Near 0 the filter trusts its model over the whole flight, an output-error
estimator: on an exactly linear plant that is close to maximum likelihood, but on the nonlinear
aircraft it settled 25 % from the reachable model and predicted fresh manoeuvres worse than the
trim model on roll rate. At the measurement noise's level (a filter-error estimator) it comes
within 3 % of the reachable model on JSBSim and predicts the regime flown better than the trim
model from 20 s on, but without excitation, or on the linear plant, it reads the feedback's
noise as model error (docs/prediction.md). How much model error there is depends on the aircraft,
its condition and the manoeuvre, so by default the filter measures it: each state's sigma_w
starts at ``state_process_fraction`` (1.0) times its measurement noise's sigma (times
``start_model_rows_factor``, 1.0, on the states whose rows are not identified), and Q_x,ii
follows the innovations (covariance matching: ``ExtendedKalman._adapted``) over
``process_noise_window`` updates (250: 50 s at T = 0.2 s), within ``process_noise_bounds``
(0.01 to 100 times the measurement noise's variance); ``process_noise_window = 0`` keeps it
fixed. ``parameter_process_noise`` Q_q (p, p) or (p,), default 0 (constant parameters). The
state block starts at x = y(k) of the first pair with covariance R + Q_x, uncorrelated with q.

The EKF needs consecutive pairs (ell = 1, the default). The state estimate travels in
``estimate.state`` (``x``, ``P_joint``, ``y_last``, and the adapted ``Q_x`` with its running
mean); when a pair does not continue the previous one (its y is not the previous y_next), the
state block is re-initialised from that y.

With numba installed (``flightid.compiled.AVAILABLE``) an update is one compiled call,
``_ekf_step``: the same equations as loops that use the structure of F (C(xh, u) has one
non-zero per column) and of H = [I 0] (S = P-[:n, :n] + R, K = P-[:, :n] S^-1,
(I - K H) M = M - K M[:n, :], no products with H). It gives the numpy path's numbers to rounding
(tested to 1e-12 relative); an S it cannot invert is handed to the numpy path, which raises
:class:`~flightid.identification.base.InnovationCovarianceError` as before. Without numba, or with
``ExtendedKalman.compiled`` set False, the numpy path runs (for FC2 about five times slower).
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import numpy as np

from flightid.arrays import read_only
from flightid.compiled import AVAILABLE, cholesky_inverse, jit
from flightid.errors import InputError
from flightid.identification.base import RecursiveEstimator, innovation_diagnostics, regression_step
from flightid.identification.structure import check_shape, regressor, state_matrix, theta_from

__all__ = ["DEFAULT_PROCESS_NOISE_BOUNDS", "DEFAULT_PROCESS_NOISE_WINDOW", "DEFAULT_START_MODEL_ROWS_FACTOR",
           "DEFAULT_STATE_PROCESS_FRACTION", "ExtendedKalman"]

#: The state process noise sigma_w as a fraction of the measurement noise sigma, at the start.
DEFAULT_STATE_PROCESS_FRACTION = 1.0
#: Updates over which the state process noise follows the innovations (0: fixed).
DEFAULT_PROCESS_NOISE_WINDOW = 250
#: Its range, as multiples of each state's measurement noise variance.
DEFAULT_PROCESS_NOISE_BOUNDS = (0.01, 100.0)
#: When the process noise adapts, the start of sigma_w on the states whose rows are not identified,
#: as a multiple of the others'.
DEFAULT_START_MODEL_ROWS_FACTOR = 1.0


class ExtendedKalman(RecursiveEstimator):
    """Extended Kalman filter on [x; q], every sample (ell = 1), its state process noise matched to its innovations.

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
    state_process_std : array_like (n,) or float, optional
        sigma_w of the state process noise (at the start, when it adapts); default
        ``state_process_fraction * noise_std``.
    state_process_fraction : float, default 1.0
        sigma_w as a fraction of the measurement noise's sigma (when ``state_process_std`` is not given).
    start_model_rows_factor : float, default 1.0
        When the process noise adapts and ``state_process_std`` is not given: sigma_w at the start
        on the states whose rows are not identified, as a multiple of the others'. Those rows are
        the start model's, and only process noise can absorb its error in them (1.5 gains up to
        0.3 points of validation fit with the designed excitation and costs up to 6 without it:
        docs/prediction.md).
    parameter_process_noise : array_like (p, p) or (p,), optional
        Q_q of the parameter random walk; default 0.
    process_noise_window : int, default 250
        Updates over which each state's process noise variance follows its innovations
        (covariance matching); 0 keeps it fixed.
    process_noise_bounds : (float, float), default (0.01, 100.0)
        The adapted variance's range, as multiples of the state's measurement noise variance.
    ell : int, default 1
    """

    method = "ekf"
    default_ell = 1
    reads_input_noise_cross_covariance = False
    filters_every_sample = True
    #: Whether updates run the compiled step (class-wide; True when numba is installed) or the numpy path.
    compiled: ClassVar[bool] = AVAILABLE

    def __init__(self, *, structure, noise_std, state_process_std=None,
                 state_process_fraction: float = DEFAULT_STATE_PROCESS_FRACTION, parameter_process_noise=None,
                 process_noise_window: int = DEFAULT_PROCESS_NOISE_WINDOW,
                 process_noise_bounds: tuple[float, float] = DEFAULT_PROCESS_NOISE_BOUNDS,
                 start_model_rows_factor: float = DEFAULT_START_MODEL_ROWS_FACTOR, ell: int | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        n, p = structure.n_states, structure.n_unknowns
        for name, value in (("state_process_fraction", state_process_fraction),
                            ("start_model_rows_factor", start_model_rows_factor)):
            if not (isinstance(value, numbers.Real) and np.isfinite(value) and value >= 0):
                raise InputError(f"`{name}` is {value!r}. Expected a number >= 0.")
        if not (float(process_noise_window).is_integer() and process_noise_window >= 0):
            raise InputError(f"`process_noise_window` is {process_noise_window!r}. Expected an integer >= 0 "
                             "(0: the process noise stays fixed).")
        if state_process_std is None:
            w = float(state_process_fraction) * self.noise_std
            if process_noise_window:
                w = np.where(structure.mask.any(axis=1), w, float(start_model_rows_factor) * w)
        else:
            w = np.asarray(state_process_std, float)
        if w.ndim == 0:
            w = np.full(n, float(w))
        check_shape(w, "state_process_std", (n,))
        Qq = np.zeros((p, p)) if parameter_process_noise is None else np.asarray(parameter_process_noise, float)
        if Qq.ndim == 1:
            check_shape(Qq, "parameter_process_noise", (p,))
            Qq = np.diag(Qq)
        check_shape(Qq, "parameter_process_noise", (p, p))
        self.state_process_std = w
        low, high = (float(b) for b in process_noise_bounds)
        if not (0.0 <= low <= high < np.inf):
            raise InputError(f"`process_noise_bounds` is {tuple(process_noise_bounds)!r}. Expected (low, high) with "
                             "0 <= low <= high, finite: multiples of the measurement noise's variance.")
        self.process_noise_window = int(process_noise_window)
        self.process_noise_bounds = (low, high)
        self.Q_joint = np.zeros((n + p, n + p))
        self.Q_joint[:n, :n] = np.diag(w**2)
        self.Q_joint[n:, n:] = Qq
        self._H = np.hstack([np.eye(n), np.zeros((n, p))])      # y = [I 0] [x; q] + eta
        self._eye_p = np.eye(p)
        # The configured Q_x and Q_q apart (the compiled step's arguments), and stand-ins (never
        # read) for the carried x, y_last and P_joint before the first update.
        self._fixed_state_process_var = read_only(w**2)
        self._parameter_process_noise = read_only(np.ascontiguousarray(Qq))
        self._no_state = np.zeros(n)
        self._no_joint = np.zeros((n + p, n + p))

    @property
    def _numpy_step(self) -> bool:
        """Whether ``_step`` runs numpy arithmetic that may warn (the compiled step does not)."""
        return not self.compiled

    @property
    def options(self) -> dict[str, Any]:
        return {**super().options, "state_process_std": self.state_process_std.tolist(),
                "process_noise_window": self.process_noise_window,
                "process_noise_bounds": list(self.process_noise_bounds),
                "parameter_random_walk": bool(np.any(self.Q_joint[self.structure.n_states:]))}

    def _initial_state(self, q, P):
        return {"x": None, "P_joint": None, "y_last": None, "P_q": None}

    def _step(self, estimate, pair):
        return self._step_compiled(estimate, pair) if self.compiled else self._step_numpy(estimate, pair)

    def _step_compiled(self, estimate, pair):
        """The update of ``_step_numpy`` as one call of ``_ekf_step``, which also decides whether
        the pair continues the previous one (y(k) equal to the carried y_last)."""
        s = self.structure
        st = estimate.state
        carried = st["x"] is not None
        if carried:
            x, Pj, y_last, P_q = st["x"], st["P_joint"], st["y_last"], st["P_q"]
        else:
            x, Pj, y_last, P_q = self._no_state, self._no_joint, self._no_state, estimate.P
        Q_x = st.get("Q_x", self._fixed_state_process_var)
        low, high = self.process_noise_bounds
        n, p = s.n_states, s.n_unknowns
        x_new, q_new, Pj_new, P_q_new = np.empty(n), np.empty(p), np.empty((n + p, n + p)), np.empty((p, p))
        nu, Q_x_new, Q_x_mean = np.empty(n), np.empty(n), np.empty(n)
        ok, nis = _ekf_step(
            pair.phi, pair.y_next, carried, y_last, x, Pj, estimate.q, estimate.P, P_q, estimate.P is not P_q,
            s.theta_known, s.rows, s.cols, self.noise_var, Q_x, self._parameter_process_noise,
            self.process_noise_window, st.get("Q_x_mean", Q_x), low, high,
            x_new, q_new, Pj_new, P_q_new, nu, Q_x_new, Q_x_mean)
        if not ok:
            # S is not finite or not positive definite, or its inverse not finite: the numpy path
            # decides with LAPACK's factorisation, and raises InnovationCovarianceError with the
            # message it always gave (or, should LAPACK accept an S the loops rejected, updates).
            with np.errstate(over="ignore", invalid="ignore"):
                return self._step_numpy(estimate, pair)
        state = {"x": x_new, "P_joint": Pj_new, "y_last": pair.y_next, "P_q": read_only(P_q_new)}
        if self.process_noise_window:
            state.update(Q_x=read_only(Q_x_new), Q_x_mean=Q_x_mean)
        return self._new(estimate, q_new, P_q_new, {"innovation": read_only(nu), "nis": nis}, state)

    def _process_noise(self, state):
        """(Q = diag(Q_x, Q_q), R + Q_x) of this update, with the adapted Q_x once there is one."""
        Q_x = state.get("Q_x", self._fixed_state_process_var)
        n = self.structure.n_states
        Q_joint = self.Q_joint.copy()
        Q_joint[:n, :n] = np.diag(Q_x)
        return Q_joint, np.diag(self.noise_var + Q_x)

    def _adapted(self, state, nu, predicted_variance) -> dict:
        """Q_x matched to the innovations (covariance matching, Myers and Tapley 1976).

        The innovation's variance is S_ii = (F P F^T)_ii + Q_x,ii + R_ii; what its square shows
        beyond the filter's own prediction, nu_i^2 - (S_ii - Q_x,ii), estimates Q_x,ii. Each state's
        Q_x,ii is the running mean of that estimate over ``process_noise_window`` updates (an
        exponential window, starting from the configured Q_x), within ``process_noise_bounds``
        times R_ii. ``predicted_variance`` is diag(S).
        """
        if not self.process_noise_window:
            return {}
        Q_x = state.get("Q_x", self._fixed_state_process_var)
        mean = state.get("Q_x_mean", Q_x)
        mean = mean + (nu**2 - predicted_variance + Q_x - mean) / self.process_noise_window
        low, high = self.process_noise_bounds
        return {"Q_x": read_only(np.clip(mean, low * self.noise_var, high * self.noise_var)), "Q_x_mean": mean}

    def _step_numpy(self, estimate, pair):
        """One EKF update with numpy: prediction, then the shared regression step with C = H."""
        s = self.structure
        n = s.n_states
        st = estimate.state
        y, u, y_next = pair.phi[:n], pair.phi[n:], pair.y_next
        q = estimate.q
        Q_joint, start_state_covariance = self._process_noise(st)
        if st["x"] is None or not np.array_equal(st["y_last"], y):
            # (Re)start the state block from the measurement, uncorrelated with q.
            x = y
            Pj = np.zeros_like(self.Q_joint)
            Pj[:n, :n] = start_state_covariance                     # R + Q_x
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
        P_pred = F @ Pj @ F.T + Q_joint                          # P- = F P F^T + Q
        xa, Pj_new, nu, S_inv = regression_step(np.concatenate((x_pred, q)), P_pred, self._H, y_next, self.R)
        P_q = read_only(Pj_new[n:, n:].copy())
        state = {"x": xa[:n], "P_joint": Pj_new, "y_last": y_next, "P_q": P_q,
                 **self._adapted(st, nu, np.diagonal(P_pred)[:n] + self.noise_var)}
        return self._new(estimate, xa[n:], P_q, innovation_diagnostics(nu, S_inv), state)


@jit
def _ekf_step(phi, y_next, carried, y_last, x_previous, P_joint_previous, q, P, P_q_previous, widen, theta_known,
              rows, cols, noise_var, state_process_var, parameter_process_noise, window, process_mean, low, high,
              x_out, q_out, Pj_out, Pq_out, nu, Q_x_out, mean_out):
    """One update of :meth:`ExtendedKalman._step_numpy` as loops, the process noise's adaptation
    (:meth:`ExtendedKalman._adapted`) included: ``(ok, nis)``, the rest written into the caller's
    arrays (a compiled call hands back each array it returns at a cost of about 1.5 us).

    Parameters
    ----------
    phi, y_next : ndarray (n+m,), (n,)
        The pair: [y(k); u(k)] and y(k+1).
    carried : bool
        Whether a previous update left a state estimate (False before the first).
    y_last : ndarray (n,)
        The previous pair's y(k+1): when the pair's y(k) is not it (or nothing is carried), the
        state block restarts, x = y(k) and P_joint = diag(R + Q_x, P).
    x_previous, P_joint_previous : ndarray (n,), (n+p, n+p)
        The carried state estimate and joint covariance (not read at a restart).
    q, P : ndarray (p,), (p, p)
        The estimate's parameters and their covariance (possibly replaced by the caller).
    P_q_previous : ndarray (p, p)
        The parameter block the previous update handed out (its P).
    widen : bool
        The caller replaced P: the parameter block of P_joint takes P - P_q_previous (not at a restart).
    theta_known, rows, cols : ndarray
        The structure's known [A B] and the row and column of each unknown.
    noise_var, state_process_var, parameter_process_noise : ndarray (n,), (n,), (p, p)
        R's diagonal, Q_x's diagonal and Q_q.
    window, process_mean, low, high : int, ndarray (n,), float, float
        The adaptation's window (0: Q_x is fixed), the running mean it carries and its bounds
        (multiples of noise_var).

    x_out, q_out, Pj_out, Pq_out, nu, Q_x_out, mean_out : ndarray (n,), (p,), (n+p, n+p), (p, p), (n,), (n,), (n,)
        Written: the state and parameter estimates, the joint covariance and its parameter block
        (a copy), the innovation y(k+1) - xh-, and the next update's Q_x with its running mean
        (Q_x itself when the window is 0).

    Returns
    -------
    ok : bool
        False when S is not finite, not positive definite or its inverse not finite (then nothing
        else is set, and the caller lets the numpy path decide).
    nis : float
        nu^T S^-1 nu.
    """
    n, width, p = y_next.shape[0], phi.shape[0], q.shape[0]
    N = n + p
    # The joint covariance the prediction starts from, and [xh; u].
    Pj, xu = np.empty((N, N)), np.empty(width)
    for j in range(width):
        xu[j] = phi[j]
    restart = not carried
    for i in range(n):
        if y_last[i] != phi[i]:                                      # not the previous pair's y(k+1)
            restart = True
    if restart:
        for a in range(N):
            for b in range(N):
                Pj[a, b] = 0.0
        for a in range(n):
            Pj[a, a] = noise_var[a] + state_process_var[a]            # R + Q_x
        for a in range(p):
            for b in range(p):
                Pj[n + a, n + b] = P[a, b]                           # uncorrelated with q
    else:
        for i in range(n):
            xu[i] = x_previous[i]
        for a in range(N):
            for b in range(N):
                Pj[a, b] = P_joint_previous[a, b]
        if widen:
            for a in range(p):
                for b in range(p):
                    Pj[n + a, n + b] += P[a, b] - P_q_previous[a, b]
    theta = theta_known.copy()                                       # Theta(qh) = [A(qh) B(qh)]
    for k in range(p):
        theta[rows[k], cols[k]] = q[k]
    c = np.empty(p)                        # C(xh, u): c_k in row rows[k] of column k, its only non-zero
    for k in range(p):
        c[k] = xu[cols[k]]
    # xa- = [Theta(qh) [xh; u]; qh]
    xa = np.empty(N)
    for i in range(n):
        total = 0.0
        for j in range(width):
            total += theta[i, j] * xu[j]
        xa[i] = total
    for k in range(p):
        xa[n + k] = q[k]
    # P- = F P F^T + Q with F = [[A, C], [0, I]]; G = the first n rows of F P.
    G = np.empty((n, N))
    for i in range(n):
        for b in range(N):
            total = 0.0
            for j in range(n):
                total += theta[i, j] * Pj[j, b]
            G[i, b] = total
    for k in range(p):
        for b in range(N):
            G[rows[k], b] += c[k] * Pj[n + k, b]
    P_pred = np.empty((N, N))
    for a in range(n):
        for b in range(n):
            total = 0.0
            for j in range(n):
                total += G[a, j] * theta[b, j]                       # (F P)_xx A^T
            P_pred[a, b] = total
        for k in range(p):
            P_pred[a, rows[k]] += G[a, n + k] * c[k]                 # + (F P)_xq C^T
        for b in range(p):
            P_pred[a, n + b] = G[a, n + b]                           # (F P)_xq I
    for a in range(p):
        for b in range(n):
            total = 0.0
            for j in range(n):
                total += Pj[n + a, j] * theta[b, j]                  # P_qx A^T
            P_pred[n + a, b] = total
        for k in range(p):
            P_pred[n + a, rows[k]] += Pj[n + a, n + k] * c[k]        # + P_qq C^T
        for b in range(p):
            P_pred[n + a, n + b] = Pj[n + a, n + b]                  # P_qq
    for a in range(n):
        P_pred[a, a] += state_process_var[a]                          # + Q = diag(Q_x, Q_q)
    for a in range(p):
        for b in range(p):
            P_pred[n + a, n + b] += parameter_process_noise[a, b]
    # S = H P- H^T + R = P-[:n, :n] + R, inverted through its Cholesky factor.
    S, L, Linv, S_inv = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    for i in range(n):
        for l in range(n):
            S[i, l] = P_pred[i, l]
        S[i, i] += noise_var[i]
    finite = True
    for i in range(n):
        for l in range(n):
            finite = finite and np.isfinite(S[i, l])
    if not (finite and cholesky_inverse(S, n, L, Linv, S_inv)):
        return False, 0.0
    total = 0.0
    for i in range(n):
        for l in range(n):
            total += S_inv[i, l]
    if not np.isfinite(total):                                       # as spd_inverse's check
        return False, 0.0
    # K = P- H^T S^-1 = P-[:, :n] S^-1 (N, n)
    K = np.empty((N, n))
    for a in range(N):
        for i in range(n):
            total = 0.0
            for l in range(n):
                total += P_pred[a, l] * S_inv[l, i]
            K[a, i] = total
    # nu = y(k+1) - H xa- = y(k+1) - xh-;  xa = xa- + K nu;  nis = nu^T S^-1 nu
    for i in range(n):
        nu[i] = y_next[i] - xa[i]
    for a in range(N):
        total = xa[a]
        for i in range(n):
            total += K[a, i] * nu[i]
        if a < n:
            x_out[a] = total
        else:
            q_out[a - n] = total
    nis = 0.0
    for i in range(n):
        for l in range(n):
            nis += nu[i] * S_inv[i, l] * nu[l]
    # Joseph form (symmetric positive semidefinite for any K, unlike P- - K H P-, which drifts
    # through round-off; base.joseph_update), with H = [I 0]: T = (I - K H) P- = P- - K P-[:n, :],
    # then (I - K H) P- (I - K H)^T = T - T[:, :n] K^T; plus K R K^T, symmetrised.
    T = np.empty((N, N))
    for a in range(N):
        for b in range(N):
            total = P_pred[a, b]
            for i in range(n):
                total -= K[a, i] * P_pred[i, b]
            T[a, b] = total
    for a in range(N):
        for b in range(a + 1):
            left, right, extra = T[a, b], T[b, a], 0.0
            for i in range(n):
                left -= T[a, i] * K[b, i]
                right -= T[b, i] * K[a, i]
                extra += K[a, i] * noise_var[i] * K[b, i]
            value = 0.5 * (left + right) + extra
            Pj_out[a, b] = value
            Pj_out[b, a] = value
    for a in range(p):
        for b in range(p):
            Pq_out[a, b] = Pj_out[n + a, n + b]
    Q_x_out[:] = state_process_var
    mean_out[:] = process_mean
    if window > 0:                                                   # ExtendedKalman._adapted
        for i in range(n):
            mean_out[i] = process_mean[i] + (nu[i] * nu[i] - S[i, i] + state_process_var[i] - process_mean[i]) / window
            Q_x_out[i] = min(max(mean_out[i], low * noise_var[i]), high * noise_var[i])
    return True, nis
