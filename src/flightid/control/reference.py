"""The reference model the aircraft is made to follow (docs/method.md section 8, paper section 8.1).

The paper does not give its reference model. Here it is the nominal plant with its three
lateral-directional modes moved, by state feedback through the plant's own surfaces, to
handling-qualities targets (MIL-F-8785C level 1, category A, class IV). Building it from the
plant's inputs makes it reachable: ``A_m - A_d`` lies in the range of ``B_d`` and ``B_m = B_d``,
so the feedforward ``u1`` of the Alag–Kaufman law follows it exactly on the nominal plant and
the feedback ``u2`` only has to correct estimation error and disturbances.

State order x = (p, r, beta, phi) [rad/s, rad/s, rad, rad]; inputs are surface deflections [rad].
"""

import dataclasses
import math
import numbers

import numpy as np
import scipy.linalg

from flightid.arrays import as_array, frozen
from flightid.axes import LATERAL, axis_named
from flightid.compiled import affine
from flightid.control.errors import ControlError
from flightid.control.lqr import bryson_input_weight, lqr_gain
from flightid.errors import InputError
from flightid.modes import axis_modes, classify_lateral_eigenvalues
from flightid.sampling import discretize

STATE_NAMES = ("p", "r", "beta", "phi")

FEEDBACK_KINDS = ("sampled", "coordinated", "continuous")

#: State weight of the "coordinated" reference-model design on (p, r, beta, phi), in which sideslip
#: and yaw rate cost most (a coordinated roll), roll rate and bank little (a brisk roll, a stable
#: spiral). Its input weight is Bryson's rule on the aircraft's surface travel, diag(1 / limit^2).
COORDINATED_STATE_WEIGHT = np.diag(LATERAL.coordinated_state_weight)

# A row of B_continuous counts as zero below this fraction of max |B_continuous|.
KINEMATIC_ROW_TOLERANCE = 1e-6


@dataclasses.dataclass(frozen=True)
class HandlingQualities:
    """Targets for the reference model's lateral-directional modes.

    The defaults sit inside MIL-F-8785C level 1 for category A flight phases of a class IV
    aircraft (docs/method.md section 8):

    - ``roll_time_constant_s`` = 0.4 s: roll-mode time constant, level 1 needs <= 1.0 s
      (MIL-F-8785C 3.3.1.2). 0.4 s is a crisp fighter roll response.
    - ``dutch_roll_damping`` = 0.6: level 1 needs >= 0.4 (3.3.1.1).
    - ``dutch_roll_frequency_rad_s`` = None keeps the plant's own Dutch-roll natural frequency
      (an F-16 near Mach 0.9 has about 4-5 rad/s); level 1 needs >= 1.0 rad/s (3.3.1.1). Keeping
      it asks the rudder only for damping, not for stiffness.
    - ``spiral_time_constant_s`` = 5.0 s: a stable spiral; level 1 allows a stable spiral or a
      divergence doubling in no less than 12 s (3.3.1.3). A stable spiral of a few seconds keeps
      the model's bank from drifting under the pilot's square wave (docs/method.md section 10).

    Parameters
    ----------
    roll_time_constant_s : float
        Target roll-subsidence time constant, > 0 and below ``spiral_time_constant_s``.
    dutch_roll_damping : float
        Target Dutch-roll damping ratio, in (0, 1) so the mode stays an oscillation.
    dutch_roll_frequency_rad_s : float or None
        Target Dutch-roll natural frequency, > 0; None keeps the plant's.
    spiral_time_constant_s : float
        Target spiral time constant (stable), > 0.
    """

    roll_time_constant_s: float = 0.4
    dutch_roll_damping: float = 0.6
    dutch_roll_frequency_rad_s: float | None = None
    spiral_time_constant_s: float = 5.0

    def __post_init__(self):
        for name in ("roll_time_constant_s", "spiral_time_constant_s"):
            _require_positive(getattr(self, name), name=name)
        if self.dutch_roll_frequency_rad_s is not None:
            _require_positive(self.dutch_roll_frequency_rad_s, name="dutch_roll_frequency_rad_s")
        zeta = self.dutch_roll_damping
        if not (isinstance(zeta, numbers.Real) and 0.0 < zeta < 1.0):
            raise InputError(f"`dutch_roll_damping` is {zeta!r}. Expected a number in (0, 1).")
        if self.roll_time_constant_s >= self.spiral_time_constant_s:
            raise InputError(
                f"`roll_time_constant_s` {self.roll_time_constant_s} is not below "
                f"`spiral_time_constant_s` {self.spiral_time_constant_s}: the roll mode is the fast one."
            )

    def poles(self, *, dutch_roll_frequency_rad_s):
        """Continuous target poles (roll, spiral, Dutch roll +, Dutch roll -) [1/s]."""
        w = dutch_roll_frequency_rad_s
        zeta = self.dutch_roll_damping
        dutch_roll = complex(-zeta * w, w * math.sqrt(1.0 - zeta**2))
        return np.array(
            [
                -1.0 / self.roll_time_constant_s,
                -1.0 / self.spiral_time_constant_s,
                dutch_roll,
                dutch_roll.conjugate(),
            ]
        )


@dataclasses.dataclass(frozen=True, eq=False)
class ReferenceModel:
    """Discrete reference model ``x_m(k+1) = A x_m(k) + B u_m(k)`` (docs/method.md section 8).

    Build it with :meth:`from_plant`; direct construction takes any ``A``, ``B``, ``dt``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        Sampling period [s].
    handling_qualities : HandlingQualities or None
        The targets the model was designed to (None when built directly).
    state_feedback : ndarray, shape (m, n), or None
        The design gain F moving the nominal plant's modes (``u = -F x``).
    feedback : str or None
        ``"sampled"`` or ``"continuous"``: how F was designed (see :meth:`from_plant`).
    nominal_A, nominal_B : ndarray or None
        The ZOH-discretised nominal plant the model was built from.
    axis : str
        ``"lateral"`` or ``"longitudinal"``: the axis whose modes :meth:`modes` names.
    """

    A: np.ndarray
    B: np.ndarray
    dt: float
    handling_qualities: HandlingQualities | None = None
    state_feedback: np.ndarray | None = None
    feedback: str | None = None
    nominal_A: np.ndarray | None = None
    nominal_B: np.ndarray | None = None
    axis: str = "lateral"

    def __post_init__(self):
        A = np.asarray(self.A, dtype=float)
        n = A.shape[0] if A.ndim == 2 else "n"
        A = as_array(A, name="A", shape=(n, n), finite=True)
        B = as_array(self.B, name="B", shape=(n, "m"), finite=True)
        _require_positive(self.dt, name="dt")
        object.__setattr__(self, "A", frozen(A))
        object.__setattr__(self, "B", frozen(B))
        object.__setattr__(self, "dt", float(self.dt))
        for name in ("state_feedback", "nominal_A", "nominal_B"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, frozen(value))

    @property
    def n_states(self):
        return self.A.shape[0]

    @property
    def n_inputs(self):
        return self.B.shape[1]

    @classmethod
    def from_plant(
        cls, *, A_continuous, B_continuous, dt, input_limits_rad, handling_qualities=None,
        feedback="coordinated", axis="lateral"
    ):
        """Reference model: the nominal plant with its lateral modes moved to targets.

        The continuous target poles are the real roll pole ``-1/tau_R``, the real spiral pole
        ``-1/tau_S`` and the Dutch-roll pair ``-zeta w +- j w sqrt(1 - zeta^2)`` (``w`` the
        plant's Dutch-roll frequency unless given). The gain F is found by pole placement
        (``scipy.signal.place_poles``) through the plant's inputs, and the plant is
        discretised with a zero-order hold, ``(A_d, B_d)``. The model input matrix is always
        ``B_m = B_d``. Two designs of F:

        - ``feedback="sampled"``: place the poles ``exp(lambda dt)`` on the discrete
          pair, ``A_m = A_d - B_d F``. This is the nominal aircraft flown by a digital
          state feedback held over each period, so ``A_m - A_d`` is exactly in the range of
          ``B_d`` (perfect following by ``u1`` on the nominal plant) and the modes sit exactly on
          the targets.
        - ``feedback="coordinated"`` (default): no pole placement; F is the discrete LQR gain on
          ``(A_d, B_d)`` with weights that penalise sideslip and yaw rate
          (:data:`COORDINATED_STATE_WEIGHT`; surface travel by Bryson's rule on
          ``input_limits_rad``), ``A_m = A_d - B_d F``. Placement leaves the eigenvectors to scipy's robustness
          criterion; on the FC2 F-16 that model answered the pilot's 5 deg aileron wave with
          10 deg of sideslip and 17 deg/s of yaw rate and needed more surface than the aircraft
          has (a quarter of the samples saturated). The coordinated model rolls with about
          0.5 deg of sideslip, never saturates there, and its modes are checked (not placed)
          against the handling-qualities targets by :meth:`modes`. Exactly reachable, like
          ``"sampled"``.
        - ``feedback="continuous"``: place ``lambda`` on the continuous pair,
          ``A_m = expm((A_c - B_c F) dt)``. The continuous model's bank row is the plant's, but
          ``A_m - A_d`` is only close to the range of ``B_d`` (see :meth:`unreachable_residual`,
          about 0.7 % on an F-16-like model at 0.2 s): the rest cannot be followed.

        Either way the bank angle stays kinematic: no surface drives ``phi`` directly (the
        ``phi`` row of ``B_continuous`` must be zero), so between samples ``phi`` is the
        integral of the plant's own ``p`` (and ``r tan(theta)``); the spiral is stabilised
        through the ailerons acting on ``p``, not by altering the kinematics.

        Parameters
        ----------
        A_continuous : array_like, shape (4, 4)
            Nominal continuous lateral state matrix, state (p, r, beta, phi).
        B_continuous : array_like, shape (4, m)
            Nominal continuous input matrix, inputs surface deflections [rad].
        dt : float
            Sampling period [s] (the paper: 0.2 s).
        input_limits_rad : array_like, shape (m,)
            The surfaces' travel [rad] (the aircraft's: ``input_limits_rad`` of the
            :class:`~flightid.aircraft.truth_model.TruthModel`);
            the coordinated design weights the inputs by it.
        handling_qualities : HandlingQualities, optional
            Mode targets; default ``HandlingQualities()``.
        feedback : {"sampled", "coordinated", "continuous"}
            How the mode-moving feedback is designed (above).
        axis : {"lateral", "longitudinal"}
            The plant's axis. On the longitudinal one (V, alpha, q, theta; elevator) the
            coordinated design's state weight is that axis's (angle of attack and pitch rate cost
            most: a damped short period; the airspeed enough to damp the phugoid;
            ``LONGITUDINAL`` in :mod:`flightid.axes`), the pitch ``theta`` is the kinematic state, and the
            placed designs, whose targets are lateral modes, are refused.

        Returns
        -------
        ReferenceModel

        Raises
        ------
        InputError
            Bad shapes, a non-zero ``phi`` row of ``B_continuous``, a plant without a Dutch-roll
            pair when its frequency is to be kept, or an unknown ``feedback``.
        ControlError
            The poles cannot be placed (the plant's inputs do not reach its modes).
        """
        Ac = as_array(A_continuous, name="A_continuous", shape=(4, 4), finite=True)
        Bc = as_array(B_continuous, name="B_continuous", shape=(4, "m"), finite=True)
        _require_positive(dt, name="dt")
        if handling_qualities is None:
            handling_qualities = HandlingQualities()
        if feedback not in FEEDBACK_KINDS:
            raise InputError(f"`feedback` is {feedback!r}. Expected one of {FEEDBACK_KINDS}.")
        plant_axis = axis_named(axis)
        kinematic = plant_axis.kinematic_index
        kinematic_row = np.max(np.abs(Bc[kinematic]))
        if kinematic_row > KINEMATIC_ROW_TOLERANCE * np.max(np.abs(Bc)):
            raise InputError(
                f"`B_continuous` row {kinematic} ({plant_axis.kinematic_state}) is {Bc[kinematic].tolist()}. "
                "Expected zeros: the angle is kinematic, no input drives it directly."
            )
        if plant_axis.name != "lateral" and feedback != "coordinated":
            raise InputError(f"`feedback` {feedback!r} places the lateral modes; on the {plant_axis.name} axis "
                             "the reference model is the coordinated design")

        frequency = handling_qualities.dutch_roll_frequency_rad_s
        if plant_axis.name != "lateral":
            frequency = 1.0         # (unused: no mode is placed)
        if frequency is None:
            try:
                plant_dutch_roll = classify_lateral_eigenvalues(np.linalg.eigvals(Ac))["dutch_roll"]
            except InputError as exc:
                raise InputError(
                    f"cannot keep the plant's Dutch-roll frequency: {exc} Give "
                    "`dutch_roll_frequency_rad_s` explicitly."
                ) from None
            frequency = abs(plant_dutch_roll)
        poles = handling_qualities.poles(dutch_roll_frequency_rad_s=frequency)

        Ad, Bd = discretize(Ac, Bc, dt)
        if feedback != "coordinated":
            from scipy.signal import place_poles  # (0.7 s to import scipy.signal: only pole placement needs it)
        try:
            if feedback == "sampled":
                F = place_poles(Ad, Bd, np.exp(poles * dt)).gain_matrix
                Am = Ad - Bd @ F
            elif feedback == "coordinated":
                F = lqr_gain(Ad, Bd, Q=np.diag(plant_axis.coordinated_state_weight),
                             R=bryson_input_weight(input_limits_rad, Bd.shape[1]))
                Am = Ad - Bd @ F
            else:
                F = place_poles(Ac, Bc, poles).gain_matrix
                Am = scipy.linalg.expm((Ac - Bc @ F) * dt)
        except ValueError as exc:
            raise ControlError(f"cannot place the reference-model poles: {exc}") from None
        return cls(
            A=np.real(Am),
            B=Bd,
            dt=dt,
            handling_qualities=handling_qualities,
            state_feedback=F,
            feedback=feedback,
            nominal_A=Ad,
            nominal_B=Bd,
            axis=plant_axis.name,
        )

    def step(self, x_model, u_model, *, check_inputs=True):
        """Next model state ``x_m(k+1) = A x_m(k) + B u_m(k)``.

        Parameters
        ----------
        x_model : array_like, shape (n,)
        u_model : array_like, shape (m,)
        check_inputs : bool
            Check shapes and finiteness (False: float arrays right by construction, as in the
            closed loop's every sample).

        Returns
        -------
        ndarray, shape (n,)
        """
        if check_inputs:
            x_model = as_array(x_model, name="x_model", shape=(self.n_states,), finite=True)
            u_model = as_array(u_model, name="u_model", shape=(self.n_inputs,), finite=True)
        return affine(self.A, x_model, self.B, u_model)

    def modes(self):
        """The model's modes, with their level-1 verdicts.

        Returns
        -------
        dict of str to flightid.modes.Mode
            Keys ``"roll"``, ``"spiral"``, ``"dutch_roll"``; on the longitudinal axis
            ``"short_period"`` and ``"phugoid"`` (a real pair: two, ``_fast`` and ``_slow``).

        Raises
        ------
        InputError
            The model is not 4-state with its axis's modes.
        """
        if self.n_states != 4:
            raise InputError(f"modes() needs a 4-state model of one axis; this one has {self.n_states}.")
        return axis_modes(self.A, axis=self.axis, dt=self.dt)

    def unreachable_residual(self):
        """Fraction of ``A - nominal_A`` outside the range of ``nominal_B``.

        ``||(I - B_d B_d^+)(A_m - A_d)||_F / ||A_m - A_d||_F``: zero (to rounding) for the
        ``"sampled"`` design, whose model the nominal plant follows exactly; the part it
        measures cannot be followed by any input.

        Raises
        ------
        InputError
            The model was not built by :meth:`from_plant`.
        """
        if self.nominal_A is None:
            raise InputError("unreachable_residual() needs a model built by from_plant().")
        difference = self.A - self.nominal_A
        coefficients, *_ = scipy.linalg.lstsq(self.nominal_B, difference)
        outside = difference - self.nominal_B @ coefficients
        return float(np.linalg.norm(outside) / np.linalg.norm(difference))


def _require_positive(value, *, name):
    valid = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (valid and math.isfinite(value) and value > 0):
        raise InputError(f"`{name}` is {value!r}. Expected a finite number > 0.")
