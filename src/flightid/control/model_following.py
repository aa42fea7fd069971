"""The Alag–Kaufman adaptive model-following law (paper section 8.1, docs/method.md section 8).

Plant ``x_p(k+1) = A_p x_p + B_p u_p``, reference ``x_m(k+1) = A_m x_m + B_m u_m``:

    u_p = u_1 + u_2
    u_1 = (B_p^T B_p)^-1 B_p^T (A_m - A_p) x_m + (B_p^T B_p)^-1 B_p^T B_m u_m
    u_2 = K (x_m - x_p),   A_p - B_p K stable (discrete LQR)

With ``e = x_m - x_p`` and the model in the range of ``B_p`` the error obeys
``e(k+1) = (A_p - B_p K) e(k)``. The paper prints ``u_2 = -K (x_m - x_p)``; that sign is an OCR
slip (docs/method.md section 8): only ``+K`` gives these error dynamics.

``A_p``, ``B_p`` are the identifier's latest ``Ah``, ``Bh``; :meth:`ModelFollowingController.adapt`
recomputes the gains from them and keeps the last good gains when it cannot trust new ones.
"""

import dataclasses
import functools
import math

import numpy as np

from flightid.arrays import as_array, frozen, read_only
from flightid.axes import axis_named
from flightid.compiled import all_finite, jit, plus, product, thin_svd
from flightid.control.errors import ControlError
from flightid.control.lqr import (
    DOUBLING_MAX_ITERATIONS,
    DOUBLING_TOLERANCE,
    bryson_input_weight,
    check_weight,
    doubling_gain,
    fallback_gain,
    spectral_radius,
)
from flightid.control.reference import ReferenceModel
from flightid.errors import InputError

# Bryson's rule, Q = diag(1 / e_max^2), for the lateral state (p, r, beta, phi): the largest
# following errors taken as acceptable are 10 deg/s, 5 deg/s, 2 deg, 10 deg.
DEFAULT_ERROR_SCALE_RAD = tuple(float(v) for v in np.deg2rad([10.0, 5.0, 2.0, 10.0]))
DEFAULT_STATE_WEIGHT = np.diag(1.0 / np.square(DEFAULT_ERROR_SCALE_RAD))
DEFAULT_STATE_WEIGHT.setflags(write=False)


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerGains:
    """Gains of the model-following law designed from one estimate (a value).

    Attributes
    ----------
    feedforward_state : ndarray, shape (m, n)
        ``F_x = (B_p^T B_p)^-1 B_p^T (A_m - A_p)``.
    feedforward_input : ndarray, shape (m, m)
        ``F_u = (B_p^T B_p)^-1 B_p^T B_m``.
    feedback : ndarray, shape (m, n)
        LQR gain ``K`` with ``A_p - B_p K`` stable.
    A_p : ndarray, shape (n, n)
        The plant estimate the gains were designed from.
    B_p : ndarray, shape (n, m)
        The plant estimate the gains were designed from.
    kept_previous : bool
        True when the latest estimate was refused and these are the earlier gains.
    reason : str or None
        Why the latest estimate was refused (None when it was used).
    """

    feedforward_state: np.ndarray
    feedforward_input: np.ndarray
    feedback: np.ndarray
    A_p: np.ndarray
    B_p: np.ndarray
    kept_previous: bool = False
    reason: str | None = None

    def __post_init__(self):
        for field in ("feedforward_state", "feedforward_input", "feedback", "A_p", "B_p"):
            object.__setattr__(self, field, frozen(getattr(self, field)))

    @functools.cached_property
    def closed_loop_spectral_radius(self) -> float:
        """Spectral radius of ``A_p - B_p K``, below one (the design checks stability without
        eigenvalues; they are computed here when asked)."""
        return spectral_radius(self.A_p - self.B_p @ self.feedback)


@dataclasses.dataclass(frozen=True, eq=False)
class ControlCommand:
    """One control command ``u_p = u_1 + u_2``, clipped to the surface limits.

    Attributes
    ----------
    u : ndarray, shape (m,)
        The command sent to the surfaces [rad], clipped.
    u_unsaturated : ndarray, shape (m,)
        ``u_1 + u_2`` (plus a surface excitation) before clipping.
    saturated : ndarray of bool, shape (m,)
        Which inputs were clipped.
    u_feedforward : ndarray, shape (m,)
        ``u_1 = F_x x_m + F_u u_m``.
    u_feedback : ndarray, shape (m,)
        ``u_2 = K (x_m - x_p)``.

    :meth:`ModelFollowingController.command` makes each array read-only (one is made every
    sample, so it is not copied again here).
    """

    u: np.ndarray
    u_unsaturated: np.ndarray
    saturated: np.ndarray
    u_feedforward: np.ndarray
    u_feedback: np.ndarray


class ModelFollowingController:
    """Alag–Kaufman adaptive model-following controller (paper section 8.1, docs/method.md section 8).

    Parameters
    ----------
    reference : ReferenceModel
        The model to follow.
    state_weight : array_like, shape (n, n), optional
        LQR weight Q on the following error ``e = x_m - x_p``. Default (4-state lateral model
        only): Bryson's rule ``diag(1/e_max^2)`` with ``e_max`` = 10 deg/s, 5 deg/s, 2 deg, 10 deg
        on (p, r, beta, phi), i.e. about diag(32.8, 131, 821, 32.8).
    input_limits_rad : sequence of float, shape (m,), or None
        Symmetric surface limits [rad], the aircraft's (``input_limits_rad`` of the
        :class:`~flightid.aircraft.truth_model.TruthModel`;
        the F-16's aileron 21.5 deg and rudder 30 deg); the command is clipped to ``+-limit``.
        None: no limits (then give ``input_weight``).
    input_weight : array_like, shape (m, m), optional
        LQR weight R on ``u_2``. Default: Bryson's rule ``diag(1/u_max^2)`` on the surface
        limits (the F-16's: about diag(7.10, 3.65)).
    condition_limit : float
        Largest 2-norm condition number of ``B_hat^T B_hat`` accepted (default 1e8).
    effectiveness_signs : array_like, shape (n, m), optional
        -1, 0 or +1: the entries of ``B_hat`` whose sign is known (a surface's effect on the
        state it mainly moves), 0 where it is not. An estimate with one of them zero or of the
        other sign is refused: a design on a reversed surface drives it the wrong way, and the
        loop departs before the identifier recovers. Default: no sign known.
    """

    def __init__(
        self,
        *,
        reference,
        input_limits_rad,
        state_weight=None,
        input_weight=None,
        condition_limit=1e8,
        effectiveness_signs=None,
    ):
        if not isinstance(reference, ReferenceModel):
            raise InputError(f"`reference` is a {type(reference).__name__}. Expected a ReferenceModel.")
        n, m = reference.n_states, reference.n_inputs
        if state_weight is None:
            if n != DEFAULT_STATE_WEIGHT.shape[0]:
                raise InputError(f"no default `state_weight` for {n} states: give one, shape ({n}, {n}).")
            state_weight = (DEFAULT_STATE_WEIGHT if reference.axis == "lateral" else
                            np.diag(1.0 / np.square(axis_named(reference.axis).following_error_scale)))
        if input_weight is None:
            if input_limits_rad is None:
                raise InputError("no default `input_weight` without `input_limits_rad`: give one of them.")
            input_weight = bryson_input_weight(input_limits_rad, m)
        self.reference = reference
        self.state_weight = frozen(as_array(state_weight, name="state_weight", shape=(n, n), finite=True))
        self.input_weight = frozen(as_array(input_weight, name="input_weight", shape=(m, m), finite=True))
        check_weight(self.state_weight, name="state_weight", definite=False)
        check_weight(self.input_weight, name="input_weight", definite=True)
        if input_limits_rad is None:
            self.input_limits_rad = None
            self._limits = np.full(m, np.inf)
        else:
            limits = as_array(input_limits_rad, name="input_limits_rad", shape=(m,), finite=True)
            if np.any(limits <= 0):
                raise InputError(f"`input_limits_rad` {limits.tolist()} has entries <= 0. Expected > 0.")
            self.input_limits_rad = self._limits = frozen(limits)
        if not (np.isfinite(condition_limit) and condition_limit >= 1.0):
            raise InputError(f"`condition_limit` is {condition_limit!r}. Expected a finite number >= 1.")
        self.condition_limit = float(condition_limit)
        signs = np.zeros((n, m)) if effectiveness_signs is None else as_array(
            effectiveness_signs, name="effectiveness_signs", shape=(n, m), finite=True)
        if not np.all(np.isin(signs, (-1.0, 0.0, 1.0))):
            raise InputError(f"`effectiveness_signs` {signs.tolist()} has entries other than -1, 0, +1.")
        self.effectiveness_signs = frozen(signs)
        self._signed = [tuple(index) for index in np.argwhere(signs != 0).tolist()]
        self._no_excitation = frozen(np.zeros(m))

    def adapt(self, *, A_hat, B_hat, previous=None):
        """Gains of the law for the latest plant estimate, or the last good ones.

        ``F_x``, ``F_u`` solve ``B_p [F_x F_u] = [A_m - A_p, B_m]`` in the least-squares sense
        (through the SVD of ``B_p``, the same solution as the normal equations of docs/method.md section 8
        without squaring the conditioning); ``K`` is :func:`~flightid.control.lqr.lqr_gain`.

        The estimate is refused when it has non-finite entries, when
        ``cond(B_hat^T B_hat) > condition_limit``, or when the LQR design fails ((A_hat, B_hat)
        not stabilisable, the Riccati equation unsolved, ``A_hat - B_hat K`` not stable), or when an
        entry of ``B_hat`` whose sign is known (``effectiveness_signs``) has lost it. Then
        ``previous`` is returned with ``kept_previous=True`` and ``reason`` set.

        Parameters
        ----------
        A_hat : array_like, shape (n, n)
            Identified discrete state matrix.
        B_hat : array_like, shape (n, m)
            Identified discrete input matrix.
        previous : ControllerGains or None
            The gains in use, kept if the new estimate is refused.

        Returns
        -------
        ControllerGains

        Raises
        ------
        InputError
            Shapes inconsistent with the reference model, or ``previous`` not ControllerGains.
        ControlError
            The estimate is refused and there is no ``previous``.
        """
        n, m = self.reference.n_states, self.reference.n_inputs
        A_p = as_array(A_hat, name="A_hat", shape=(n, n), finite=False)
        B_p = as_array(B_hat, name="B_hat", shape=(n, m), finite=False)
        if previous is not None and not isinstance(previous, ControllerGains):
            raise InputError(f"`previous` is a {type(previous).__name__}. Expected ControllerGains or None.")
        try:
            self._check_signs(B_p)
            gains = self._design(A_p, B_p)
        except ControlError as exc:
            if previous is None:
                raise
            return dataclasses.replace(previous, kept_previous=True, reason=str(exc))
        return gains

    def _check_signs(self, B_p):
        for row, column in self._signed:
            if not B_p[row, column] * self.effectiveness_signs[row, column] > 0:
                raise ControlError(f"B_hat[{row}, {column}] = {B_p[row, column]:.4g} has lost the sign the aircraft's "
                                   f"surface has there ({self.effectiveness_signs[row, column]:+.0f}).")

    def _design(self, A_p, B_p):
        with np.errstate(over="ignore", invalid="ignore"):   # (numpy path) a divergence is reported as failure
            outcome, condition, F_x, F_u, K = _design_kernel(
                np.ascontiguousarray(A_p), np.ascontiguousarray(B_p), self.reference.A, self.reference.B,
                self.state_weight, self.input_weight, self.condition_limit, DOUBLING_TOLERANCE,
                DOUBLING_MAX_ITERATIONS)
        if outcome == NOT_FINITE:
            raise ControlError("plant estimate has non-finite entries.")
        if outcome == ILL_CONDITIONED:
            raise ControlError(
                f"B_hat^T B_hat is ill-conditioned: condition number {condition:.3g} > "
                f"limit {self.condition_limit:.3g}."
            )
        if outcome == DOUBLING_FAILED:
            K = fallback_gain(A_p, B_p, self.state_weight, self.input_weight)
        F_x, F_u, K = map(read_only, (F_x, F_u, K))
        return ControllerGains(feedforward_state=F_x, feedforward_input=F_u, feedback=K, A_p=A_p, B_p=B_p)

    def command(self, gains, *, x_plant, x_model, u_model, excitation=None, check_inputs=True):
        """Control ``u_p = F_x x_m + F_u u_m + K (x_m - x_p) (+ excitation)``, clipped to the limits.

        Parameters
        ----------
        gains : ControllerGains
            From :meth:`adapt`.
        x_plant : array_like, shape (n,)
            Plant state estimate (the filter of eq. (24)).
        x_model : array_like, shape (n,)
            Reference-model state.
        u_model : array_like, shape (m,)
            Pilot (reference-model) input.
        excitation : array_like, shape (m,), optional
            A designed input added at the surfaces, after the law and before the limits (the
            flight-test way; the feedback opposes part of it).
        check_inputs : bool
            Check the gains' type and the vectors' shapes and finiteness (False: float arrays
            right by construction, as in the closed loop's every sample).

        Returns
        -------
        ControlCommand
        """
        if check_inputs:
            if not isinstance(gains, ControllerGains):
                raise InputError(f"`gains` is a {type(gains).__name__}. Expected ControllerGains.")
            n, m = self.reference.n_states, self.reference.n_inputs
            x_plant = as_array(x_plant, name="x_plant", shape=(n,), finite=True)
            x_model = as_array(x_model, name="x_model", shape=(n,), finite=True)
            u_model = as_array(u_model, name="u_model", shape=(m,), finite=True)
            if excitation is not None:
                excitation = as_array(excitation, name="excitation", shape=(m,), finite=True)
        m = self._limits.shape[0]
        law, saturated = np.empty((4, m)), np.empty(m, dtype=bool)
        _control_law(gains.feedforward_state, gains.feedforward_input, gains.feedback, x_plant, x_model, u_model,
                     self._no_excitation if excitation is None else excitation, self._limits, law, saturated)
        u_1, u_2, u, clipped = read_only(law)
        return ControlCommand(u=clipped, u_unsaturated=u, saturated=read_only(saturated), u_feedforward=u_1,
                              u_feedback=u_2)


@jit
def _control_law(F_x, F_u, K, x_p, x_m, u_m, excitation, limits, law, saturated):
    """The law (module docstring) into ``law`` (4, m), its rows u_1, u_2, u_1 + u_2 + excitation
    and that clipped to +-limits, and ``saturated`` (m,), which were clipped: as loops, since it
    runs every sample, where small BLAS calls cost more than the sums. (It fills arrays the caller
    made: each array a compiled call returns costs more to hand back than this whole law.)"""
    m, n = K.shape
    u_1, u_2, u, clipped = law[0], law[1], law[2], law[3]
    for i in range(m):
        feedforward = 0.0                                     # u_1 = F_x x_m + F_u u_m
        feedback = 0.0                                        # u_2 = K (x_m - x_p)
        for j in range(n):
            feedforward += F_x[i, j] * x_m[j]
            feedback += K[i, j] * (x_m[j] - x_p[j])
        for j in range(m):
            feedforward += F_u[i, j] * u_m[j]
        u_1[i], u_2[i] = feedforward, feedback
        u[i] = feedforward + feedback + excitation[i]
        # (Written so that a NaN stays NaN, as np.clip keeps it: the run must not hide it.)
        clipped[i] = math.copysign(limits[i], u[i]) if abs(u[i]) > limits[i] else u[i]
        saturated[i] = clipped[i] != u[i]


#: Outcomes of :func:`_design_kernel`.
DESIGNED, NOT_FINITE, ILL_CONDITIONED, DOUBLING_FAILED = 0, 1, 2, 3


@jit
def _design_kernel(A_p, B_p, A_m, B_m, Q, R, condition_limit, tolerance, max_iterations):
    """(outcome, cond(B_p^T B_p), F_x, F_u, K) of one design in one compiled call, without LAPACK
    (its small calls, cold after JSBSim's steps, cost more than this whole design)."""
    n, m = B_p.shape
    F_x, F_u = np.zeros((m, n)), np.zeros((m, m))
    if not all_finite(A_p, B_p):
        return NOT_FINITE, math.nan, F_x, F_u, np.zeros((m, n))
    # One SVD B_p = U diag(s) V^T gives the conditioning (a finite limit implies full rank)
    # and the least-squares feedforward V diag(1/s) U^T [A_m - A_p, B_m], as lstsq computes it.
    U, singular_values, V = thin_svd(B_p)
    smallest, largest = singular_values.min(), singular_values.max()
    condition = (largest / smallest) ** 2 if smallest > 0.0 else math.inf
    if not condition <= condition_limit:
        return ILL_CONDITIONED, condition, F_x, F_u, np.zeros((m, n))
    pseudo_inverse = np.empty((m, n))                                   # V diag(1/s) U^T
    for i in range(m):
        for l in range(n):
            total = 0.0
            for j in range(m):
                total += V[i, j] * U[l, j] / singular_values[j]
            pseudo_inverse[i, l] = total
    F_x, F_u = product(pseudo_inverse, plus(A_m, A_p, -1.0)), product(pseudo_inverse, B_m)
    solved, K = doubling_gain(A_p, B_p, Q, R, tolerance, max_iterations)
    return (DESIGNED if solved else DOUBLING_FAILED), condition, F_x, F_u, K
