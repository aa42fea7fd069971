"""Flying the nonlinear JSBSim aircraft from trim: one axis's inputs in, that axis's state out.

The paper's experiment is lateral only and assumes the longitudinal motion stays at trim. On
the nonlinear aircraft it does not by itself (docs/method.md section 10): in bank the lift's vertical part
drops and the bare F-16 loses about 1200 m in a minute of the pilot's square wave. A simple
altitude hold on the elevator and a Mach hold on the throttle, run at JSBSim's own rate, keep
the trim the lateral model was linearised about (:class:`LongitudinalHold`, its gains fitted to
each aircraft). A longitudinal flight holds the other axis the
same way: wings level with the sideslip at trim, by a state feedback on the aircraft's own
lateral model (:class:`LateralHold`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flightid.aircraft.condition import FC2, FlightCondition
from flightid.aircraft.jsbsim_model import aircraft_spec, engine_count, load_aircraft
from flightid.aircraft.systems import SURFACE_SUM
from flightid.aircraft.trim import JSBSIM_DT_S, METRES_PER_FOOT, TrimPoint, trim
from flightid.aircraft.truth_model import build_truth_model
from flightid.axes import LATERAL, axis_named
from flightid.errors import FlightIdError

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class LongitudinalHold:
    """Gains of the altitude hold (elevator) and Mach hold (throttle).

    Elevator command (normalised, JSBSim's is positive nose-down) about its trim value::

        de = -(k_altitude e_h + k_integral int e_h - k_climb hdot + k_bank (1/max(cos(phi), 0.3) - 1) - k_pitch_rate q)

    with ``e_h = h_ref - h`` in metres; throttle about trim::

        dt = k_mach e_M + k_mach_integral int e_M

    Tuned on the bare F-16 at FC2 under the paper's 5 deg aileron square wave (another aircraft's
    elevator gains are fitted to it: :meth:`fitted`). The hold is a
    JSBSim system (:data:`flightid.aircraft.systems.HOLD_SYSTEM`) run inside JSBSim every
    ``every_steps`` frames (default 4: 30 Hz, ten times the bandwidth it needs), so that the
    120 Hz steps need no Python in between.
    """

    k_altitude: float = 0.0015
    k_integral: float = 0.0003
    k_climb: float = 0.006
    k_bank: float = 0.12
    k_pitch_rate: float = 0.0
    k_mach: float = 8.0
    k_mach_integral: float = 1.5
    every_steps: int = 4

    @classmethod
    def fitted(cls, *, condition: FlightCondition, aircraft: str, airframe: str) -> LongitudinalHold:
        """The hold for ``aircraft``: on the F-16 the gains tuned on it; on another model, the
        elevator's gains (altitude, its integral, climb, bank) times a factor of
        :data:`HOLD_GAIN_FACTORS` and the throttle's times one of :data:`THROTTLE_GAIN_FACTORS`,
        the pair whose loops damp the aircraft's own longitudinal truth model best
        (:func:`altitude_loop_damping`, with the throttle's effect :func:`throttle_effect` flown).
        With the F-16's gains the A320 and pa28 fly a slowly growing altitude and speed
        oscillation (the A320's 380 m and 0.08 Mach by 275 s); with the F-16's throttle gains the
        pa28's, whose throttle moves its airspeed a fifteenth as fast, grows to 12 % of its speed
        in 300 s. A model without a longitudinal truth model (an elevator flightid cannot drive:
        the OV10's) keeps the F-16's. Fitted once per process for each aircraft and condition."""
        return _fitted_hold(condition, aircraft, airframe)

    def scaled(self, factor: float, *, throttle: float = 1.0) -> LongitudinalHold:
        """The hold with the elevator's gains times ``factor`` and the throttle's times ``throttle``."""
        return dataclasses.replace(self, **{name: factor * getattr(self, name) for name in (
            "k_altitude", "k_integral", "k_climb", "k_bank", "k_pitch_rate")},
            **{name: throttle * getattr(self, name) for name in ("k_mach", "k_mach_integral")})


@functools.lru_cache(maxsize=64)
def _fitted_hold(condition: FlightCondition, aircraft: str, airframe: str) -> LongitudinalHold:
    hold = LongitudinalHold()
    if aircraft == "f16":
        return hold
    try:
        model = build_truth_model(condition=condition, aircraft=aircraft, airframe=airframe, axis="longitudinal")
    except FlightIdError:
        return hold
    effect = throttle_effect(condition=condition, aircraft=aircraft, airframe=airframe)
    candidates = [hold.scaled(elevator, throttle=throttle)
                  for elevator in HOLD_GAIN_FACTORS for throttle in THROTTLE_GAIN_FACTORS]
    return max(candidates, key=lambda candidate: altitude_loop_damping(model, candidate, throttle_effect=effect))


#: The factors :meth:`LongitudinalHold.fitted` chooses among for the elevator: 0.5 to 50, 21 steps
#: evenly in log.
HOLD_GAIN_FACTORS = tuple(float(f) for f in np.geomspace(0.5, 50.0, 21))
#: The factors for the throttle: 1 to 10, 11 steps evenly in log (never below the F-16's gains,
#: which held the speed of every other aircraft studied within 2.4 % but the pa28's).
THROTTLE_GAIN_FACTORS = tuple(float(f) for f in np.geomspace(1.0, 10.0, 11))
#: The throttle step of :func:`throttle_effect`, either way from trim, and the flight it is read from (s).
THROTTLE_STEP, THROTTLE_FLIGHT_S = 0.05, 6.0


def throttle_effect(*, condition: FlightCondition, aircraft: str, airframe: str) -> float:
    """How fast the throttle accelerates the trimmed aircraft: d(dV/dt)/d(throttle), m/s^2 per unit
    of every engine's normalised throttle, flown. Two flights from trim with the holds off, every
    throttle :data:`THROTTLE_STEP` above and below its trim; the difference of the airspeed's
    slopes over the last half of :data:`THROTTLE_FLIGHT_S` (once a spool or a propeller has
    followed). The longitudinal truth model has no throttle column: an engine's own states are
    not among its four."""
    slopes = []
    for step in (THROTTLE_STEP, -THROTTLE_STEP):
        flight = JSBSimFlight(condition=condition, aircraft=aircraft, airframe=airframe, hold=None)
        fdm = flight.fdm
        for engine in range(engine_count(aircraft)):
            fdm[f"fcs/throttle-cmd-norm[{engine}]"] = min(max(flight.trim.throttle + step, 0.0), 1.0)
        frames = int(round(THROTTLE_FLIGHT_S / flight.dt))
        speed = np.empty(frames)
        for frame in range(frames):
            fdm.run()
            speed[frame] = fdm["velocities/vt-fps"] * METRES_PER_FOOT
        late = slice(frames // 2, frames)
        slopes.append(np.polyfit(np.arange(frames)[late] * flight.dt, speed[late], 1)[0])
    return float((slopes[0] - slopes[1]) / (2 * THROTTLE_STEP))


def altitude_loop_damping(model, hold: LongitudinalHold, *, throttle_effect: float) -> float:
    """The smallest damping ratio of the longitudinal truth model ``model`` (V, alpha, q, theta)
    closed by the hold's elevator and throttle loops, linearised about level trim::

        hdot = V0 (theta - alpha),   d/dt int e_h = e_h = -h,   d/dt int e_M = e_M = -V / a
        de = travel * (k_h h - k_i int e_h + k_climb hdot + k_q q)       (normalised, nose-down positive)
        dV/dt += throttle_effect * (k_M e_M + k_Mi int e_M)

    with a = V0 / M0 the speed of sound at trim. Negative: the loops diverge."""
    n = len(model.state_names)
    V, alpha, q, theta = (model.state_names.index(name) for name in ("V", "alpha", "q", "theta"))
    h, h_integral, mach_integral = n, n + 1, n + 2     # the altitude and the errors' integrals, appended
    speed = model.trim.true_airspeed_m_s
    sound = speed / model.condition.mach
    A = np.zeros((n + 3, n + 3))
    A[:n, :n] = model.A_continuous
    A[h, theta], A[h, alpha] = speed, -speed
    A[h_integral, h] = -1.0
    A[mach_integral, V] = -1.0 / sound
    A[V, V] -= throttle_effect * hold.k_mach / sound
    A[V, mach_integral] += throttle_effect * hold.k_mach_integral
    gain = np.zeros(n + 3)
    gain[[h, h_integral, theta, alpha, q]] = (hold.k_altitude, -hold.k_integral, hold.k_climb * speed,
                                              -hold.k_climb * speed, hold.k_pitch_rate)
    B = np.zeros(n + 3)
    B[:n] = model.B_continuous[:, 0]
    poles = np.linalg.eigvals(A + model.input_limits_rad[0] * np.outer(B, gain))
    return float(min(-pole.real / abs(pole) for pole in poles if abs(pole) > 1e-9))


@dataclass(frozen=True)
class LateralHold:
    """What holds the rest of the aircraft in a longitudinal flight: wings level on aileron and
    rudder, and the airspeed's mean on the throttle.

    The wings-level gain is the linear-quadratic regulator of the aircraft's own lateral truth
    model at the flight's condition, with state weight ``diag(state_weight)`` on (p, r, beta, phi)
    and input weight Bryson's rule on the surface travel, so that the aileron and rudder sign
    conventions, which differ between models, come from the model and not from a table
    (:func:`flightid.aircraft.systems.lateral_hold_system`).

    The energy hold is a slow proportional and integral loop on every engine's throttle, on the
    error of the energy height, altitude plus airspeed as the height it is worth
    (:func:`flightid.aircraft.systems.speed_hold_system`): ``k_speed`` of throttle per m/s of airspeed
    error (``k_speed g / V`` per m), ``k_speed_integral`` per m/s held a second. Without it the
    drag of the manoeuvres, which the trim throttle does not replace, is paid in altitude: the bare
    F-16 sank 5.5 m/s and left the 500 m envelope at 90 s, the 737 at 235 s. Both run inside
    JSBSim every ``every_steps`` frames.
    """

    state_weight: tuple[float, float, float, float] = (1.0, 1.0, 10.0, 10.0)
    k_speed: float = 0.01
    k_speed_integral: float = 0.002
    every_steps: int = 4

    def gain(self, *, condition: FlightCondition, aircraft: str, airframe: str) -> np.ndarray:
        """(2, 4): surface deflection (rad) per unit of (p, r, beta, phi) from trim."""
        lateral = build_truth_model(condition=condition, aircraft=aircraft, airframe=airframe)
        R = np.diag(1.0 / np.square(lateral.input_limits_rad))
        P = scipy.linalg.solve_continuous_are(lateral.A_continuous, lateral.B_continuous,
                                              np.diag(self.state_weight), R)
        return np.linalg.solve(R, lateral.B_continuous.T @ P)


@dataclass(frozen=True)
class AircraftState:
    """The full state of the nonlinear aircraft at one instant, for records and telemetry."""

    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    sideslip_rad: float
    alpha_rad: float
    mach: float
    airspeed_m_s: float
    groundspeed_m_s: float
    climb_rate_m_s: float
    throttle: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float
    aileron_rad: float
    rudder_rad: float
    elevator_rad: float


class JSBSimFlight:
    """The JSBSim aircraft trimmed at ``condition``, flown with held inputs of one axis.

    Parameters
    ----------
    condition : FlightCondition
        Trim point and start position.
    aircraft : str
        JSBSim model name ("f16").
    airframe : {"bare", "augmented"}
    hold : LongitudinalHold or LateralHold or None or "default"
        The hold of the other axis: altitude and Mach for a lateral flight, wings level for a
        longitudinal one ("default": the axis's, with its default gains); ``None`` leaves the other
        axis's inputs at trim.
    axis : {"lateral", "longitudinal"}
        The axis flown: its inputs are commanded, its state is read (:mod:`flightid.axes`).
    """

    def __init__(
        self,
        *,
        condition: FlightCondition = FC2,
        aircraft: str = "f16",
        airframe: str = "bare",
        hold: LongitudinalHold | LateralHold | None | str = "default",
        axis: str = "lateral",
    ) -> None:
        self.axis = axis_named(axis)
        if isinstance(hold, str):
            hold = LateralHold() if self.axis.name == "longitudinal" else LongitudinalHold.fitted(
                condition=condition, aircraft=aircraft, airframe=airframe)
        self.condition = condition
        self.spec = aircraft_spec(aircraft, airframe, axis)
        self._airframe = airframe
        self._lateral_positions = aircraft_spec(aircraft, airframe).surface_positions
        self.fdm = load_aircraft(aircraft, airframe, hold_every_steps=hold.every_steps if hold else 4, axis=axis)
        self.trim: TrimPoint = trim(self.fdm, condition)
        self.hold = hold
        self.dt = JSBSIM_DT_S
        self.steps = 0
        fdm = self.fdm
        if self.axis.name == "longitudinal":
            self._trim_state = np.array([fdm["velocities/vt-fps"] * METRES_PER_FOOT, self.trim.alpha_rad, 0.0,
                                         self.trim.theta_rad])
            if airframe == "bare":      # the bare elevator takes command and pitch trim summed: hold one of them
                fdm["fcs/elevator-cmd-norm"] = fdm["fcs/elevator-cmd-norm"] + fdm["fcs/pitch-trim-cmd-norm"]
                fdm["fcs/pitch-trim-cmd-norm"] = 0.0
        else:
            self._trim_state = np.array([0.0, 0.0, self.trim.beta_rad, self.trim.phi_rad])
        self._state_properties = self.axis.state_properties
        self._sums = [SURFACE_SUM.format(index=i) for i in range(len(self.spec.surface_positions))]
        #: Each surface's deflection at trim (rad): what a propeller's torque and slipstream ask of the
        #: aileron and rudder (0.03 and 0.004 rad on the pa28; 1e-5 on the F-16). The commands and
        #: deflections of a flight are perturbations from it, as the linear model's are.
        self.trim_deflection_rad = np.array([self.fdm[position] for position in self.spec.surface_positions])
        #: The mean deflection of each surface over the last :meth:`step` (rad, from trim), as the
        #: aerodynamics flew it: the command after the actuator (a rate limit makes it lag a large step).
        self.mean_deflection_rad = np.zeros(len(self._sums))
        if isinstance(hold, LongitudinalHold):
            self._engage_hold(hold)
        elif isinstance(hold, LateralHold):
            self._engage_lateral_hold(hold.gain(condition=condition, aircraft=aircraft, airframe=airframe))
            self._engage_speed_hold(hold)

    @property
    def time_s(self) -> float:
        return self.steps * self.dt

    def model_state(self) -> np.ndarray:
        """The axis's state as perturbations from trim, SI units (body axes): (p, r, beta, phi) or
        (V, alpha, q, theta)."""
        fdm = self.fdm
        return np.array([fdm[name] * factor for name, factor in self._state_properties]) - self._trim_state

    def step(
        self,
        *,
        surfaces_rad: np.ndarray,
        duration_s: float,
        on_substep: Callable[[JSBSimFlight], None] | None = None,
    ) -> None:
        """Command the axis's inputs to ``surfaces_rad`` from their trim deflections for ``duration_s``
        of JSBSim steps; the deflections they flew are :attr:`mean_deflection_rad` afterwards.

        ``on_substep`` is called after every JSBSim step (telemetry samples at 120 Hz).
        """
        fdm = self.fdm
        for command, deflection_rad, trim_rad, (low, high) in zip(
                self.spec.commands, surfaces_rad, self.trim_deflection_rad, self.spec.command_scales_rad, strict=True):
            deflection_rad = trim_rad + float(deflection_rad)
            fdm[command] = min(max(deflection_rad / (high if deflection_rad >= 0 else low), -1.0), 1.0)
        run = fdm.run
        frames = int(round(duration_s / self.dt))
        before = self._surface_sums()
        for _ in range(frames):
            run()
            self.steps += 1
            if on_substep is not None:
                on_substep(self)
        self.mean_deflection_rad = (self._surface_sums() - before) / max(frames, 1) - self.trim_deflection_rad

    def _surface_sums(self) -> np.ndarray:
        fdm = self.fdm
        return np.array([fdm[name] for name in self._sums])

    def _engage_hold(self, hold: LongitudinalHold) -> None:
        """Set the hold system's references (the trim point) and gains, and engage it."""
        fdm = self.fdm
        for name, value in (("altitude-m", self.condition.altitude_m), ("mach", self.condition.mach),
                            ("elevator-trim-norm", fdm["fcs/elevator-cmd-norm"]),
                            ("throttle-trim-norm", self.trim.throttle), ("k-altitude", hold.k_altitude),
                            ("k-integral", hold.k_integral), ("k-climb", hold.k_climb), ("k-bank", hold.k_bank),
                            ("k-pitch-rate", hold.k_pitch_rate), ("k-mach", hold.k_mach),
                            ("k-mach-integral", hold.k_mach_integral), ("engaged", 1.0)):
            fdm[f"flightid/hold/{name}"] = value

    def _engage_lateral_hold(self, gain: np.ndarray) -> None:
        """Set the wings-level hold's references (the trim), its gains per normalised command and
        each command's trim value, and engage it."""
        fdm = self.fdm
        lateral = aircraft_spec(self.spec.name, self._airframe)
        base = "flightid/lateral-hold"
        for j, reference in enumerate((0.0, 0.0, self.trim.beta_rad, self.trim.phi_rad)):
            fdm[f"{base}/reference-{j}"] = reference
        for i, (command, scales) in enumerate(zip(lateral.commands, lateral.command_scales_rad, strict=True)):
            fdm[f"{base}/trim-{i}-norm"] = fdm[command]
            for j in range(len(LATERAL.states)):
                fdm[f"{base}/k-{i}-{j}"] = gain[i, j] / min(scales)
        fdm[f"{base}/engaged"] = 1.0

    def _engage_speed_hold(self, hold: LateralHold) -> None:
        fdm = self.fdm
        base = "flightid/speed-hold"
        speed = self._trim_state[0]
        height_per_speed = speed / GRAVITY_M_S2
        for name, value in (("altitude-m", self.condition.altitude_m), ("airspeed-m-s", speed),
                            ("height-per-speed-s", height_per_speed), ("throttle-trim-norm", self.trim.throttle),
                            ("k-energy", hold.k_speed / height_per_speed),
                            ("k-integral", hold.k_speed_integral / height_per_speed), ("engaged", 1.0)):
            fdm[f"{base}/{name}"] = value

    def state(self) -> AircraftState:
        """The full aircraft state now."""
        fdm = self.fdm
        return AircraftState(
            time_s=self.time_s,
            latitude_deg=fdm["position/lat-geod-deg"],
            longitude_deg=fdm["position/long-gc-deg"],
            altitude_m=fdm["position/h-sl-meters"],
            roll_rad=fdm["attitude/phi-rad"],
            pitch_rad=fdm["attitude/theta-rad"],
            yaw_rad=fdm["attitude/psi-rad"],
            roll_rate_rad_s=fdm["velocities/p-rad_sec"],
            pitch_rate_rad_s=fdm["velocities/q-rad_sec"],
            yaw_rate_rad_s=fdm["velocities/r-rad_sec"],
            sideslip_rad=fdm["aero/beta-rad"],
            alpha_rad=fdm["aero/alpha-rad"],
            mach=fdm["velocities/mach"],
            airspeed_m_s=fdm["velocities/vt-fps"] * METRES_PER_FOOT,
            groundspeed_m_s=fdm["velocities/vg-fps"] * METRES_PER_FOOT,
            climb_rate_m_s=fdm["velocities/h-dot-fps"] * METRES_PER_FOOT,
            throttle=fdm["fcs/throttle-cmd-norm"],
            velocity_north_m_s=fdm["velocities/v-north-fps"] * METRES_PER_FOOT,
            velocity_east_m_s=fdm["velocities/v-east-fps"] * METRES_PER_FOOT,
            velocity_down_m_s=fdm["velocities/v-down-fps"] * METRES_PER_FOOT,
            aileron_rad=fdm[self._lateral_positions[0]],
            rudder_rad=fdm[self._lateral_positions[1]],
            elevator_rad=fdm["fcs/elevator-pos-rad"],
        )
