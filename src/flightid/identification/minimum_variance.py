"""The on-line minimum-variance (MV) identifier of Kotob & Kaufman (docs/method.md sections 3-5).

Per identification on the pair (y(k), u(k)) -> y(k+1) (every ``ell``-th sample):

    M(k)    = P(k-1) + Q                                       (26)   (Q = 0: constant form)
    R_omega = omega(k-1) + R_eq                                (16)
    K(k)    = M C^T [C M C^T + R_omega]^-1                     (14), (27)
    P(k)    = (I - K C) M (I - K C)^T + K R_omega K^T          (15), (28) in Joseph form
    qh(k)   = qh(k-1) + K (z - C qh(k-1)) + P(k) g             (9), (21)

Choices (docs/method.md section 3, all recorded in :attr:`MinimumVariance.options`):

``noise_model="exact"`` (default)
    R_omega = E{e e^T} = R + E{A R A^T}, cross terms between known and unknown entries included:
    R_omega = R + Ah R Ah^T + E{C_eta (E{q q^T} - qh qh^T) C_eta^T}. The matching bias correction
    is g_k = sigma_{c_k}^2 (R_omega^-1 Ah)_{r_k c_k} with Ah the full current A.
``known_rows="independent"`` (default) or ``"correlated"``
    With the exact R_omega, the equation errors of the known rows (r and phi for FC2) correlate
    with the identified rows' through A R A^T. ``"correlated"`` keeps those cross terms
    (docs/method.md section 2: the known rows then carry information); ``"independent"`` drops them, so the known
    rows carry neither information nor their own model error into the estimates. Known rows are
    never exactly right outside a simulation of the linear model: on the nonlinear aircraft they
    are the trim model's, and after a 50 % aileron failure the r row's aileron entry is wrong too,
    which with the cross terms kept left b11 9 % off on noise-free data (docs/closed_loop_bias.md).
``noise_model="literal"``
    The paper's split: omega = E{C_eta E{q q^T} C_eta^T} from the unknowns only (13b),
    R_eq = R + A_s R A_s^T from the known entries A_s only, no cross terms; the correction is
    g = H qh(k-1), H = E{C_eta^T R_omega^-1 C_eta} (21).
``second_moment="conditional"`` (default)
    E{q q^T} = qh qh^T + M (conditional on the data).
``second_moment="prior"``
    The paper's T(k) = T(k-1) + Q, T(0) = q0 q0^T + P0 (29), (30).
``closed_loop_correction=True`` (default; beyond the paper)
    Given the closed loop's E{u(k) eta(k)^T}, g covers the input columns too: the feedback
    makes u(k) from the measured state, so the input regressors are correlated with the
    equation error (derived and measured in docs/closed_loop_bias.md). Without that
    cross-covariance (open loop) the correction is the paper's.
``estimate_noise=True``
    R is estimated on-line (beyond the paper): the equation error of row i has variance
    sigma_i^2 + sum_j a_ij^2 sigma_j^2, linear in sigma^2. The running mean of
    nu_i^2 - (C M C^T)_ii (innovation squared less its parameter-error part) and of the design
    I + Ah o Ah are solved for sigma^2 after every update (clipped at ``noise_floor``). The moment
    uses the posterior residual r = z - C qh(k), whose covariance is R_omega - C P(k) C^T, so
    r_i^2 + (C P(k) C^T)_ii estimates (R_omega)_ii without the large, sign-changing transient of
    the prior innovation (which starts near the initial error, not the noise); the given
    ``noise_std`` is the initial guess, weighted as ``noise_prior_weight`` pseudo-updates. The
    mean becomes exponential with window ``noise_window`` updates (default 300) so the transient
    of the first updates, when the estimates are far from truth, is forgotten; the design uses the
    current Ah. The next update uses the new R.

All rows of z are kept, also rows without unknowns (docs/method.md section 2). With the exact R_omega and
``known_rows="correlated"`` their equation errors correlate with the identified rows' and carry
information; by default (``known_rows="independent"``) that coupling is dropped, since known rows
that are not exactly right (the trim model's rows on a nonlinear aircraft, a row after a failure)
would leak their error into the estimate (docs/closed_loop_bias.md section 3). Then the known
rows change nothing in q or P, and the batch kernel leaves them out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from flightid.arrays import read_only
from flightid.errors import InputError
from flightid.identification import kernels
from flightid.identification.base import (
    InnovationCovarianceError,
    RecursiveEstimator,
    innovation_diagnostics,
    regression_step,
    spd_inverse,
)
from flightid.identification.noise import (
    bias_vector,
    column_noise_weights,
    estimate_noise_variances,
    unknown_noise_variances,
    weighted_noise_covariance,
)
from flightid.identification.structure import ParameterStructure, check_shape, state_matrix, theta_from

__all__ = ["MinimumVariance", "MinimumVarianceConfig", "equation_error_covariance", "mv_update"]

SECOND_MOMENTS = ("conditional", "prior")
NOISE_MODELS = ("exact", "literal")
KNOWN_ROWS = ("independent", "correlated")


def equation_error_covariance(structure, R, noise_var, weights, A_part, X):
    """R_omega = R + A_part R A_part^T + E{C_eta X C_eta^T} (16).

    exact:   A_part = Ah (full current A),   X = Cov(q)          (M, or T - qh qh^T)
    literal: A_part = A_s (known entries),   X = E{q q^T}        (qh qh^T + M, or T)
    """
    ARA = (A_part * noise_var) @ A_part.mT     # A R A^T with R diagonal (batches over leading axes)
    return R + ARA + weighted_noise_covariance(structure, X, weights)


@dataclass(frozen=True, eq=False)
class MinimumVarianceConfig:
    """The equations of one MV update: the structure, the noise and the paper's choices (a value).

    :class:`MinimumVariance` and :class:`~flightid.identification.batched.BatchedEstimator`
    apply it through :func:`mv_update` (numpy, any leading run axes) or the compiled kernels
    (the default form). Derived read-only arrays: ``R`` = diag(sigma^2), ``column_weights``
    (:func:`~flightid.identification.noise.column_noise_weights`), ``unknown_noise_var``
    sigma_{c_k}^2 (0 on input columns), ``known_state_matrix`` A_s, and ``corrects``: whether
    eq. (21) applies (bias reduction on, and some identified regressor noisy).
    """

    structure: ParameterStructure
    noise_var: np.ndarray
    bias_reduction: bool = True
    noise_model: str = "exact"
    second_moment: str = "conditional"
    process_noise: np.ndarray | None = None
    closed_loop_correction: bool = True
    known_rows: str = "independent"

    def __post_init__(self):
        if self.second_moment not in SECOND_MOMENTS:
            raise InputError(f"`second_moment` is {self.second_moment!r}. Expected one of {SECOND_MOMENTS}.")
        if self.noise_model not in NOISE_MODELS:
            raise InputError(f"`noise_model` is {self.noise_model!r}. Expected one of {NOISE_MODELS}.")
        if self.known_rows not in KNOWN_ROWS:
            raise InputError(f"`known_rows` is {self.known_rows!r}. Expected one of {KNOWN_ROWS}.")
        s, var = self.structure, read_only(np.array(self.noise_var, dtype=float))
        unknown_var = read_only(unknown_noise_variances(s, var))
        derived = {"noise_var": var, "R": read_only(np.diag(var)),
                   "column_weights": read_only(column_noise_weights(s, var)), "unknown_noise_var": unknown_var,
                   "known_state_matrix": read_only(s.theta_known[:, :s.n_states].copy()),
                   # 1 where two rows' equation errors may correlate in R_omega (all, or none across
                   # identified and known rows)
                   "row_coupling": read_only(_row_coupling(s, self.known_rows)),
                   # (21) is zero when no identified regressor is noisy (sigma = 0 on their state
                   # columns, and no input column whose closed-loop noise the extension would add)
                   "corrects": bool(self.bias_reduction and (unknown_var.any() or (
                       self.closed_loop_correction and var.any() and bool((s.cols >= s.n_states).any()))))}
        for name, value in derived.items():
            object.__setattr__(self, name, value)

    @property
    def compiled_form(self) -> bool:
        """Exact R_omega (either second moment): the form the compiled kernels run."""
        return self.noise_model == "exact"


def _row_coupling(structure: ParameterStructure, known_rows: str) -> np.ndarray:
    identified = structure.mask.any(axis=1)
    if known_rows == "correlated":
        return np.ones((structure.n_states,) * 2)
    return (identified[:, None] == identified[None, :]).astype(float)


class MVStep(NamedTuple):
    """What :func:`mv_update` returns (each with the caller's leading run axes)."""

    q: np.ndarray
    P: np.ndarray
    innovation: np.ndarray
    S_inv: np.ndarray
    T: np.ndarray | None


def mv_update(config: MinimumVarianceConfig, q, P, C, z, *, T=None, noise_var=None,
              input_noise_cross_covariance=None) -> MVStep:
    """One MV identification, eqs. (9), (14)-(16), (21), (26), (29), on any leading run axes.

    Parameters
    ----------
    config : MinimumVarianceConfig
    q, P : ndarray (..., p), (..., p, p)
        The estimate before the update.
    C, z : ndarray (..., n, p), (..., n)
        The regression of the pair (:func:`~flightid.identification.structure.regression_terms`).
    T : ndarray (..., p, p), optional
        The prior-form second moment T(k-1) (29); needed when ``config.second_moment == "prior"``.
    noise_var : ndarray (n,), optional
        sigma^2 to use instead of the configured one (on-line noise estimation).
    input_noise_cross_covariance : ndarray (..., m, n), optional
        E{u(k) eta(k)^T} of a closed loop; the correction (21) then covers the input columns
        (when ``config.closed_loop_correction``).
    """
    s = config.structure
    if noise_var is None:
        var, R, weights, unknown_var, corrects = (config.noise_var, config.R, config.column_weights,
                                                  config.unknown_noise_var, config.corrects)
    else:
        var, R, weights = noise_var, np.diag(noise_var), column_noise_weights(s, noise_var)
        unknown_var = unknown_noise_variances(s, noise_var)
        corrects = config.bias_reduction and bool(unknown_var.any())
    Q = config.process_noise
    M = P if Q is None else P + Q                             # M(k) = P(k-1) + Q  (26)
    A_hat = state_matrix(s, q)                                # current full A (known + qh)
    qq = q[..., :, None] * q[..., None, :]
    # Second moment of q in omega (13b): conditional qh qh^T + M, or the prior T (29, 30).
    if config.noise_model == "exact":
        X = M if config.second_moment == "conditional" else T - qq
        R_omega = equation_error_covariance(s, R, var, weights, A_hat, X) * config.row_coupling
    else:
        X = qq + M if config.second_moment == "conditional" else T
        R_omega = equation_error_covariance(s, R, var, weights, config.known_state_matrix, X)
    q_new, P_new, nu, S_inv = regression_step(q, M, C, z, R_omega)   # (9), (14), (15)
    if corrects:
        W = spd_inverse(R_omega, "equation-error covariance R_omega")
        # (21): qh(k) += P(k) g; literal g = H qh(k-1) (unknown part of A), exact g uses all of Ah.
        A_bias = A_hat if config.noise_model == "exact" else A_hat - config.known_state_matrix
        cross = input_noise_cross_covariance if config.closed_loop_correction else None
        q_new = q_new + np.matvec(P_new, bias_vector(s, W, A_bias, unknown_var, cross))
    if T is not None and Q is not None:
        T = T + Q                                             # T(k) = T(k-1) + Q   (29)
    return MVStep(q_new, P_new, nu, S_inv, T)


class MinimumVariance(RecursiveEstimator):
    """The paper's minimum-variance identifier, eqs. (9), (14)-(16), (21), (25)-(30).

    Parameters
    ----------
    structure : ParameterStructure
    noise_std : array_like (n,) or float
        sigma of the measurement noise (the initial guess when ``estimate_noise``).
    bias_reduction : bool, default True
        Apply the correction of eq. (21) (matched to ``noise_model``, docs/method.md section 4).
    ell : int, default 2
        Identification period; the caller identifies on disjoint pairs (y(0), y(1)),
        (y(ell), y(ell+1)), ... With ell = 1 the cross terms of section 4.2 are ignored.
    process_noise : array_like (p, p) or (p,), optional
        Q of the random walk q(k) = q(k-1) + v (26)-(30); None or zeros: constant parameters.
    second_moment : {"conditional", "prior"}
    noise_model : {"exact", "literal"}
    closed_loop_correction : bool, default True
        Extend the correction (21) to the input columns when an update is given the closed
        loop's ``input_noise_cross_covariance`` (docs/closed_loop_bias.md); False is the paper's
        form, which assumes the inputs independent of the measurement noise.
    known_rows : {"independent", "correlated"}, optional
        Whether the exact R_omega keeps the correlation of the known rows' equation errors with
        the identified rows' (module docstring). Default "independent", but "correlated" with
        ``estimate_noise``: the on-line noise estimate needs the known rows' information while the
        estimates are far off (with independent rows it diverged from a start at 50 %).
    estimate_noise : bool, default False
    noise_prior_weight : float, default 1.0
    noise_floor : float, default 1e-12
        Lower bound of each estimated noise variance.
    noise_window : float, default 300
        Effective window (updates) of the residual moment when ``estimate_noise``.
    compiled : bool, optional
        Use the compiled kernel (``flightid.identification.kernels``) for the exact R_omega with
        known noise (either second moment). Default: whenever numba is installed and the form is
        that one; ``False`` forces the numpy path. Both give the same estimates to rounding
        (tested to 1e-10).

    Attributes
    ----------
    config : MinimumVarianceConfig
        The equations every update applies.

    Examples
    --------
    >>> import numpy as np
    >>> from flightid.identification import ParameterStructure, MinimumVariance
    >>> s = ParameterStructure(mask=np.array([[True, True]]), theta=np.zeros((1, 2)))
    >>> mv = MinimumVariance(structure=s, noise_std=[0.01])
    >>> est = mv.initial(q0=[0.5, 0.5])
    >>> est = mv.update(est, y=[1.0], u=[1.0], y_next=[1.8])
    >>> est.updates, est.q.shape
    (1, (2,))
    """

    method = "mv"
    default_ell = 2

    def __init__(self, *, structure, noise_std, bias_reduction: bool = True, ell: int | None = None,
                 process_noise=None, second_moment: str = "conditional", noise_model: str = "exact",
                 closed_loop_correction: bool = True, known_rows: str | None = None,
                 estimate_noise: bool = False,
                 noise_prior_weight: float = 1.0, noise_floor: float = 1e-12, noise_window: float = 300.0,
                 compiled: bool | None = None):
        super().__init__(structure=structure, noise_std=noise_std, ell=ell)
        p = structure.n_unknowns
        Q = None
        if process_noise is not None:
            Q = np.asarray(process_noise, dtype=float)
            if Q.ndim == 1:
                check_shape(Q, "process_noise", (p,))
                Q = np.diag(Q)
            check_shape(Q, "process_noise", (p, p))
            if not np.all(np.isfinite(Q)) or np.any(np.linalg.eigvalsh(0.5 * (Q + Q.T)) < -1e-12):
                raise InputError("`process_noise` must be a finite symmetric positive semidefinite matrix.")
            Q = read_only(0.5 * (Q + Q.T))                 # kept even if zero: the random-walk path
        if not noise_prior_weight > 0:
            raise InputError(f"`noise_prior_weight` must be > 0, got {noise_prior_weight!r}.")
        if not noise_window >= 1:
            raise InputError(f"`noise_window` must be >= 1, got {noise_window!r}.")
        if known_rows is None:
            known_rows = "correlated" if estimate_noise else "independent"
        elif estimate_noise and known_rows != "correlated":
            raise InputError("`estimate_noise=True` needs known_rows='correlated' (the noise estimate diverges "
                             "without the known rows' information while the estimates are far off).")
        self.config = MinimumVarianceConfig(
            structure=structure, noise_var=self.noise_var, bias_reduction=bool(bias_reduction),
            noise_model=noise_model, second_moment=second_moment, process_noise=Q,
            closed_loop_correction=bool(closed_loop_correction), known_rows=known_rows)
        self.estimate_noise = bool(estimate_noise)
        self.noise_prior_weight = float(noise_prior_weight)
        self.noise_floor = float(noise_floor)
        self.noise_window = float(noise_window)
        compiled_form = self.config.compiled_form and not self.estimate_noise
        if compiled and not (compiled_form and kernels.AVAILABLE):
            raise InputError("`compiled=True` needs numba, noise_model='exact' and estimate_noise=False.")
        self.compiled = compiled_form and kernels.AVAILABLE if compiled is None else bool(compiled)
        self._numpy_step = not self.compiled
        self._kernel_arguments = kernels.fixed_arguments(self.config) if self.compiled else None

    @property
    def options(self) -> dict[str, Any]:
        c = self.config
        return {
            **super().options,
            "bias_reduction": c.bias_reduction,
            "second_moment": c.second_moment,
            "noise_model": c.noise_model,
            "random_walk": c.process_noise is not None,
            "closed_loop_correction": c.closed_loop_correction,
            "known_rows": c.known_rows,
            "estimate_noise": self.estimate_noise,
        }

    def _initial_state(self, q, P):
        state = {}
        if self.config.second_moment == "prior":
            state["T"] = np.outer(q, q) + P                       # T(0) = E{q(0) q(0)^T}
        if self.estimate_noise:
            n = self.structure.n_states
            A = theta_from(self.structure, q)[:, :n]
            design = np.eye(n) + A * A                            # I + A o A
            state.update(noise_var=self.noise_var.copy(), noise_design=design,
                         noise_moment=design @ self.noise_var, noise_weight=self.noise_prior_weight)
        return state

    def _step(self, estimate, pair):
        st = estimate.state
        if self.compiled:
            T = st.get("T")
            out = kernels.mv_step(estimate.q, estimate.P, pair.phi, pair.y_next, pair.input_noise_cross_covariance,
                                  self._kernel_arguments, T)
            if out is None:
                raise InnovationCovarianceError(
                    "The innovation covariance or R_omega is not positive definite (Cholesky failed): lost "
                    "excitation, a zero noise level on a row without unknowns, or bad input.")
            q_new, P_new, nu, nis = out
            Q = self.config.process_noise
            state = None if T is None or Q is None else {**st, "T": T + Q}        # T(k) = T(k-1) + Q  (29)
            return self._new(estimate, q_new, P_new, {"innovation": read_only(nu), "nis": float(nis)}, state)
        step = mv_update(self.config, estimate.q, estimate.P, pair.C, pair.z, T=st.get("T"),
                         noise_var=st["noise_var"] if self.estimate_noise else None,
                         input_noise_cross_covariance=pair.input_noise_cross_covariance)
        diagnostics = innovation_diagnostics(step.innovation, step.S_inv)
        state = None
        if self.config.second_moment == "prior" or self.estimate_noise:
            state = dict(st)
            if step.T is not None:
                state["T"] = step.T
            if self.estimate_noise:
                state.update(self._noise_step(st, pair.z - pair.C @ step.q, pair.C, step.P,
                                              state_matrix(self.structure, estimate.q)))
                diagnostics["noise_std"] = np.sqrt(state["noise_var"])
        return self._new(estimate, step.q, step.P, diagnostics, state)

    def _noise_step(self, st, residual, C, P, A_hat):
        """Running means of the residual moment and design; solve for sigma^2 (module docstring)."""
        n = self.structure.n_states
        w = st["noise_weight"] + 1.0
        CPCt_diag = np.einsum("ip,pq,iq->i", C, P, C)            # diag(C P(k) C^T)
        design = np.eye(n) + A_hat * A_hat                        # I + Ah o Ah with the current Ah
        # E{r r^T} = R_omega - C P(k) C^T for the posterior residual r = z - C qh(k).
        # Running mean, turning into an exponential one of window ``noise_window`` so that the
        # transient of the first updates (estimates far from truth) is forgotten.
        moment = st["noise_moment"] + (residual * residual + CPCt_diag - st["noise_moment"]) / min(
            w, self.noise_window)
        floor = np.full(n, self.noise_floor)
        return {"noise_var": estimate_noise_variances(design, moment, floor), "noise_design": design,
                "noise_moment": moment, "noise_weight": w}
