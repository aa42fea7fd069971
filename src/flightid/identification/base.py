"""The shared interface of every recursive identifier, its estimate value and shared kernels.

An estimator is a configured strategy (Stone Soup style): it holds the structure, the noise model
and the options, never the running estimate. The running estimate is a frozen
:class:`ParameterEstimate` value; :meth:`RecursiveEstimator.update` returns a *new* one.

Every estimator identifies on sample pairs ``(y(k), u(k), y(k+1))``; the caller schedules the
pairs (every ``ell``-th sample, docs/method.md section 3). The template :meth:`RecursiveEstimator.update`
checks shapes, skips and counts a non-finite sample (the estimate is returned unchanged apart from
``skipped``), then calls the subclass's ``_step``.

Numerical choices shared by all estimators:

- The innovation covariance S is inverted through its Cholesky factor (``spd_inverse``); a
  failure raises :class:`InnovationCovarianceError` (lost excitation or bad input), never a silent
  ``pinv``.
- The covariance update uses the Joseph form P = (I - K C) M (I - K C)^T + K R K^T, which is
  symmetric positive (semi)definite for *any* gain K, unlike P = M - K C M which loses symmetry
  and definiteness through round-off over long runs (filterpy's reasoning).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dtrtri as _dtrtri

from flightid.arrays import read_only
from flightid.compiled import all_finite
from flightid.errors import EstimatorError, InputError
from flightid.identification.structure import (
    ParameterStructure,
    as_array,
    check_shape,
    regression_terms,
    theta_blocks,
)

__all__ = [
    "ParameterEstimate",
    "RecursiveEstimator",
    "RegressionPair",
    "InnovationCovarianceError",
    "spd_inverse",
    "kalman_gain",
    "joseph_update",
    "regression_step",
    "default_P0",
    "information_weight",
]

_EMPTY: Mapping[str, Any] = MappingProxyType({})


class NonFiniteEstimateError(EstimatorError):
    """An update overflowed: a finite but extreme sample produced a non-finite estimate."""


class InnovationCovarianceError(EstimatorError):
    """The innovation covariance (or R_omega) is not symmetric positive definite: its Cholesky
    factorisation failed. This means lost excitation, a zero noise model on a row without
    unknowns, or bad input; it is reported rather than hidden by a pseudo-inverse."""


@dataclass(frozen=True, eq=False)
class ParameterEstimate:
    """The value of a recursive identifier after some updates.

    Attributes
    ----------
    q : ndarray (p,)
        Estimate of the unknown parameters, row-major order of the structure's mask.
    P : ndarray (p, p)
        Its covariance (for MV the conditional covariance of eq. 11; see each method for what its
        P means).
    structure : ParameterStructure
        The structure q belongs to (gives ``theta``, ``A``, ``B``, ``names``).
    updates : int
        Number of identifications performed (pairs absorbed).
    skipped : int
        Number of pairs skipped because a value was NaN or infinite.
    diagnostics : Mapping
        Of the last update: ``innovation`` (n,) z - C q before the update, ``nis`` the normalised
        innovation squared nu^T S^-1 nu (chi-square with n degrees of freedom when the model is
        right), plus method-specific entries.
    state : Mapping
        Method-specific values carried from update to update (the EKF's state estimate, the
        prior-form second moment T, the on-line noise estimate, ...).
    """

    q: np.ndarray
    P: np.ndarray
    structure: ParameterStructure
    updates: int = 0
    skipped: int = 0
    diagnostics: Mapping[str, Any] = field(default_factory=lambda: _EMPTY)
    state: Mapping[str, Any] = field(default_factory=lambda: _EMPTY)

    def __post_init__(self):
        # A value: q and P are read-only (the estimators make them so; a hand-built one is copied),
        # which is what lets theta, A and B be computed once.
        for name in ("q", "P"):
            value = getattr(self, name)
            if not (isinstance(value, np.ndarray) and not value.flags.writeable and value.dtype == float):
                object.__setattr__(self, name, read_only(np.array(value, dtype=float)))

    @property
    def theta(self) -> np.ndarray:
        """The full [A B] (n, n+m), the known entries with q in the unknown ones (read-only)."""
        return self._blocks()[0]

    @property
    def A(self) -> np.ndarray:
        """Ah (n, n), contiguous and read-only."""
        return self._blocks()[1]

    @property
    def B(self) -> np.ndarray:
        """Bh (n, m), contiguous and read-only."""
        return self._blocks()[2]

    def _blocks(self):
        # Computed once per estimate (a value: q is read-only); the closed loop reads A and B
        # every sample. Kept in the instance dict, past the frozen dataclass's __setattr__.
        blocks = self.__dict__.get("_theta_blocks")
        if blocks is None:
            s = self.structure
            blocks = self.__dict__["_theta_blocks"] = tuple(
                read_only(block) for block in theta_blocks(s.theta_known, s.rows, s.cols, self.q, s.n_states))
        return blocks

    @property
    def std(self) -> np.ndarray:
        """Standard errors sqrt(diag P) of q."""
        return np.sqrt(np.diag(self.P))

    def as_dict(self) -> dict[str, float]:
        """``{name: value}`` of the unknowns."""
        return dict(zip(self.structure.names, self.q.tolist(), strict=True))

    def widened(self, *, relative_std: float, absolute_std: float) -> ParameterEstimate:
        """The same estimate with P + diag((relative_std abs(q) + absolute_std)^2): each parameter
        allowed to have moved by that much (after a detected change of the aircraft)."""
        return replace(self, P=read_only(self.P + np.diag((relative_std * np.abs(self.q) + absolute_std) ** 2)))


# ---------------------------------------------------------------------- shared kernels
# Small pure functions. They accept stacked leading axes (a batch of runs) where noted.

def spd_inverse(S: np.ndarray, what: str = "innovation covariance") -> np.ndarray:
    """Inverse of a symmetric positive definite matrix through its Cholesky factor.

    S = L L^T, S^-1 = L^-T L^-1 (symmetric by construction). Batches over leading axes (one
    2-D matrix goes straight to LAPACK ``dpotrf``/``dtrtri``, which is several times faster
    than the numpy wrappers for 4 x 4). Raises :class:`InnovationCovarianceError` when the
    factorisation fails.
    """
    if S.ndim == 2:
        L, info = _dpotrf(S, lower=1)          # S = L L^T
        if info == 0:
            Linv, info = _dtrtri(L, lower=1)   # L^-1
        failed = info != 0
    else:
        try:
            Linv = np.linalg.inv(np.linalg.cholesky(S))
            failed = False
        except np.linalg.LinAlgError:
            failed = True
    if failed:
        raise InnovationCovarianceError(
            f"The {what} is not positive definite (Cholesky failed): lost excitation, a zero "
            f"noise level on a row without unknowns, or bad input. Its diagonal is "
            f"{np.diagonal(S, axis1=-2, axis2=-1).tolist()}."
        )
    S_inv = Linv.mT @ Linv                     # S^-1 = L^-T L^-1
    if not math.isfinite(S_inv.sum()):
        raise InnovationCovarianceError(f"The {what} has a non-finite inverse (diagonal "
                                        f"{np.diagonal(S, axis1=-2, axis2=-1).tolist()}).")
    return S_inv


def kalman_gain(M: np.ndarray, C: np.ndarray, R_w: np.ndarray):
    """Gain of eq. (14)/(27): K = M C^T [C M C^T + R_w]^-1, with R_w = omega + R_eq.

    Returns ``(K, S, S_inv)`` with S the innovation covariance. Batches over leading axes.
    """
    MCt = M @ C.mT          # M C^T            (p, n)
    S = C @ MCt + R_w                          # C M C^T + R_w    (n, n)
    # (No explicit symmetrisation: Cholesky reads one triangle only.)
    S_inv = spd_inverse(S)
    return MCt @ S_inv, S, S_inv               # K = M C^T S^-1   (p, n)


@functools.lru_cache(maxsize=32)
def _eye(p: int) -> np.ndarray:
    eye = np.eye(p)
    eye.flags.writeable = False
    return eye


def joseph_update(M: np.ndarray, K: np.ndarray, C: np.ndarray, R_w: np.ndarray) -> np.ndarray:
    """Covariance update (15)/(28) in Joseph form: P = (I - K C) M (I - K C)^T + K R_w K^T.

    Algebraically equal to P = M - K C M for the optimal K of eq. (14), but symmetric positive
    semidefinite for any K and far less sensitive to round-off. Batches over leading axes.
    """
    IKC = _eye(M.shape[-1]) - K @ C                   # I - K C
    P = IKC @ M @ IKC.mT + K @ R_w @ K.mT
    return 0.5 * (P + P.mT)  # remove round-off asymmetry


def regression_step(q: np.ndarray, M: np.ndarray, C: np.ndarray, z: np.ndarray, R_w: np.ndarray):
    """One Kalman-type measurement update of the regression z = C q + e, Cov(e) = R_w.

    K = M C^T [C M C^T + R_w]^-1 (14), q+ = q + K (z - C q) (9), P+ in Joseph form (15).
    Returns ``(q_plus, P_plus, nu, S_inv)``. Batches over leading axes.
    """
    K, S, S_inv = kalman_gain(M, C, R_w)
    nu = z - np.matvec(C, q)                   # innovation z - C q(k-1)
    q_plus = q + np.matvec(K, nu)              # q(k) = q(k-1) + K nu        (9)
    P_plus = joseph_update(M, K, C, R_w)       # P(k) = (I-KC) M (I-KC)^T + K R_w K^T   (15)
    return q_plus, P_plus, nu, S_inv


def information_weight(structure: ParameterStructure, noise_var: np.ndarray) -> np.ndarray:
    """W = R^-1 (n, n) for the least-squares-type peers. A zero sigma is allowed only on rows
    without unknowns (their regressor row is zero, so their weight does not matter; it is set 0)."""
    rows = structure.mask.any(axis=1)
    if np.any((noise_var == 0) & rows):
        raise InputError("`noise_std` must be > 0 on every row with unknowns for weight R^-1; got "
                         f"zeros on rows {np.flatnonzero((noise_var == 0) & rows).tolist()}.")
    return np.diag(np.where(noise_var > 0, 1.0 / np.where(noise_var > 0, noise_var, 1.0), 0.0))


def default_P0(q0: np.ndarray) -> np.ndarray:
    """Default initial covariance: diag((abs(q0) + 1)^2).

    Each initial value may be wrong by 100 % of itself plus one unit (the paper starts every
    estimate at 50 % of truth, i.e. wrong by abs(q0)); weakly informative for small entries.
    """
    return np.diag((np.abs(q0) + 1.0) ** 2)


# ---------------------------------------------------------------------- the template
class RegressionPair:
    """One identification's data: the pair (y(k), u(k)) -> y(k+1) and its regression (docs/method.md section 2).

    Attributes
    ----------
    phi : ndarray (n+m,)
        [y(k); u(k)].
    y_next : ndarray (n,)
        y(k+1).
    C : ndarray (n, p)
        The regressor C(y(k), u(k)) (eqs. 3, 8), built on first use (the compiled MV and EKF
        steps read phi and y_next themselves).
    z : ndarray (n,)
        The pseudo-measurement z(k) = y(k+1) - D(y(k), u(k)) s (eq. 7), built with C.
    input_noise_cross_covariance : ndarray (m, n) or None
        E{u(k) eta(k)^T}: how much of the measurement noise of y(k) a feedback carried into u(k);
        None in open loop (docs/closed_loop_bias.md).
    """

    __slots__ = ("_structure", "_terms", "input_noise_cross_covariance", "phi", "y_next")

    def __init__(self, structure: ParameterStructure, phi: np.ndarray, y_next: np.ndarray,
                 input_noise_cross_covariance: np.ndarray | None = None) -> None:
        self._structure, self.phi, self.y_next = structure, phi, y_next
        self.input_noise_cross_covariance = input_noise_cross_covariance
        self._terms = None

    @property
    def C(self) -> np.ndarray:
        return self._regression()[0]

    @property
    def z(self) -> np.ndarray:
        return self._regression()[1]

    def _regression(self) -> tuple[np.ndarray, np.ndarray]:
        if self._terms is None:
            self._terms = regression_terms(self._structure, self.phi, self.y_next)
        return self._terms


class RecursiveEstimator:
    """Template of every recursive identifier on sample pairs (Stone Soup style strategy).

    Subclasses set ``method`` and ``default_ell`` and implement ``_step(estimate, pair)``, which
    performs one identification on a finite :class:`RegressionPair` (its C and z built on first
    use); they may override ``_initial_state``.

    Parameters
    ----------
    structure : ParameterStructure
        Which entries of [A B] are unknown.
    noise_std : array_like (n,) or float
        Standard deviations sigma_i of the measurement noise eta (eq. 2), R = diag(sigma^2).
    ell : int, optional
        Identification period in samples (the caller identifies on pairs k = 0, ell, 2 ell, ...);
        default ``default_ell`` of the method.
    """

    method: ClassVar[str] = ""
    default_ell: ClassVar[int] = 1
    #: Whether the method carries a state estimate from one pair to the next, and so needs every
    #: consecutive pair (the EKF, the decoupled filter): a closed loop then does not thin its pairs.
    filters_every_sample: ClassVar[bool] = False
    #: Whether ``_step`` reads ``pair.input_noise_cross_covariance``: a closed loop computes it
    #: (a small product every identified pair) only for a method that does.
    reads_input_noise_cross_covariance: ClassVar[bool] = True
    #: Whether ``_step`` runs numpy arithmetic that may warn on overflow (a compiled one does not).
    _numpy_step: bool = True

    def __init__(self, *, structure: ParameterStructure, noise_std, ell: int | None = None):
        if not isinstance(structure, ParameterStructure):
            raise InputError(f"`structure` must be a ParameterStructure, got {type(structure).__name__}.")
        self.structure = structure
        n = structure.n_states
        sigma = np.asarray(noise_std, dtype=float)
        if sigma.ndim == 0:
            sigma = np.full(n, float(sigma))
        check_shape(sigma, "noise_std", (n,))
        if not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise InputError(f"`noise_std` must be finite and >= 0, got {sigma.tolist()}.")
        self.noise_std = read_only(sigma)
        self.noise_var = read_only(sigma**2)
        self.R = read_only(np.diag(self.noise_var))
        ell = self.default_ell if ell is None else ell
        if int(ell) != ell or ell < 1:
            raise InputError(f"`ell` must be an integer >= 1, got {ell!r}.")
        self.ell = int(ell)

    # ------------------------------------------------------------------ public interface
    @property
    def options(self) -> dict[str, Any]:
        """Every choice this estimator runs with (recorded in results, docs/method.md section 3)."""
        return {"method": self.method, "ell": self.ell, "noise_std": self.noise_std.tolist()}

    def initial(self, theta0=None, P0=None, *, q0=None) -> ParameterEstimate:
        """The starting estimate.

        Parameters
        ----------
        theta0 : array_like (n, n+m), optional
            Full [A B] whose unknown entries are the initial values (known entries ignored).
        P0 : array_like (p, p) or float, optional
            Initial covariance; a float means ``P0 * I``; default :func:`default_P0`.
        q0 : array_like (p,), optional
            The initial unknowns directly (instead of ``theta0``). Default: zeros.
        """
        s = self.structure
        p = s.n_unknowns
        if theta0 is not None and q0 is not None:
            raise InputError("Give `theta0` or `q0`, not both.")
        if theta0 is not None:
            q = as_array(theta0, "theta0", s.mask.shape, finite=False)[s.mask].copy()
        elif q0 is not None:
            q = as_array(q0, "q0", (p,)).copy()
        else:
            q = np.zeros(p)
        if not np.all(np.isfinite(q)):
            raise InputError("The initial unknowns (`theta0`/`q0`) must be finite.")
        if P0 is None:
            P = default_P0(q)
        elif np.ndim(P0) == 0:
            P = float(P0) * np.eye(p)
        else:
            P = as_array(P0, "P0", (p, p), finite=True).copy()
        P = 0.5 * (P + P.T)
        try:
            np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            raise InputError("`P0` must be symmetric positive definite.") from None
        return ParameterEstimate(q=read_only(q), P=read_only(P), structure=s,
                                 state=MappingProxyType(self._initial_state(q, P)))

    def update(self, estimate: ParameterEstimate, *, y, u, y_next,
               input_noise_cross_covariance=None) -> ParameterEstimate:
        """One identification on the pair (y(k), u(k)) -> y(k+1); returns a new estimate.

        A pair with any NaN or infinite value is skipped: the returned estimate equals the input
        one except ``skipped`` + 1 (nothing is absorbed). ``input_noise_cross_covariance``
        (m, n) is E{u(k) eta(k)^T} in a closed loop (see :class:`RegressionPair`); the
        estimators that correct for it (MV) use it, the others ignore it.
        """
        phi, y_next = self._check_pair(y, u, y_next)
        if not all_finite(phi, y_next):                          # NaN/Inf anywhere
            return replace(estimate, skipped=estimate.skipped + 1)
        if input_noise_cross_covariance is not None:
            s = self.structure
            cross = as_array(input_noise_cross_covariance, "input_noise_cross_covariance", (s.n_inputs, s.n_states))
            if not all_finite(cross, y_next):                # (y_next is finite already: a second array to pass)
                raise InputError("`input_noise_cross_covariance` has non-finite entries; expected finite values.")
            input_noise_cross_covariance = cross
        pair = RegressionPair(self.structure, phi, y_next, input_noise_cross_covariance)
        if self._numpy_step:
            # Overflow is not hidden: a finite sample must give a finite estimate or a named error.
            with np.errstate(over="ignore", invalid="ignore"):
                new = self._step(estimate, pair)
        else:
            new = self._step(estimate, pair)
        if not all_finite(new.q, new.P):
            raise NonFiniteEstimateError(
                f"The {self.method} update gave a non-finite estimate: the sample (largest magnitude "
                f"{max(np.max(np.abs(phi)), np.max(np.abs(y_next))):.3g}) is out of range for the filter's arithmetic.")
        return new

    # ------------------------------------------------------------------ helpers for subclasses
    def _initial_state(self, q: np.ndarray, P: np.ndarray) -> dict[str, Any]:
        return {}

    def _check_pair(self, y, u, y_next):
        s = self.structure
        y = np.asarray(y, dtype=float)
        u = np.asarray(u, dtype=float)
        y_next = np.asarray(y_next, dtype=float)
        if y.shape != (s.n_states,):
            check_shape(y, "y", (s.n_states,))
        if u.shape != (s.n_inputs,):
            check_shape(u, "u", (s.n_inputs,))
        if y_next.shape != (s.n_states,):
            check_shape(y_next, "y_next", (s.n_states,))
        return np.concatenate((y, u)), y_next

    def _new(self, estimate: ParameterEstimate, q, P, diagnostics, state=None) -> ParameterEstimate:
        """The next estimate value (one more update), from arrays this update made.

        Every update builds one, so it is filled in directly: the fields are exactly those
        ``ParameterEstimate(...)`` would hold (its ``__post_init__`` would copy nothing here).
        """
        new = object.__new__(ParameterEstimate)
        new.__dict__.update(q=read_only(q), P=read_only(P), structure=estimate.structure,
                            updates=estimate.updates + 1, skipped=estimate.skipped,
                            diagnostics=MappingProxyType(diagnostics),
                            state=estimate.state if state is None else MappingProxyType(state))
        return new

    def _step(self, estimate: ParameterEstimate, pair: RegressionPair) -> ParameterEstimate:
        raise NotImplementedError

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items() if k != "method")
        return f"{type(self).__name__}({opts})"


def innovation_diagnostics(nu: np.ndarray, S_inv: np.ndarray) -> dict[str, Any]:
    """``innovation`` nu and ``nis`` = nu^T S^-1 nu of one update."""
    return {"innovation": read_only(nu), "nis": float(nu @ S_inv @ nu)}
