"""The linear truth model as a plant, with a flown track for telemetry."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from flightid.aircraft.flight import AircraftState
from flightid.aircraft.truth_model import TruthModel
from flightid.sampling import discretize
from flightid.testbed.plants.base import Plant

EARTH_RADIUS_M = 6_371_000.0
GRAVITY_M_S2 = 9.80665
#: Telemetry sub-steps per sample: 24 at T = 0.2 s is JSBSim's own 120 Hz.
SUBSTEPS = 24


class LinearPlant(Plant):
    """``x(k+1) = A x(k) + B u(k)`` (paper eq. 1), the truth model exactly.

    The other axis stays at trim. For telemetry the plant also flies a track from the condition's
    start point, the state between samples coming from the continuous model: on the lateral axis
    the heading integrates ``psi' = (r cos(phi)) / cos(theta)`` at the trim airspeed; on the
    longitudinal the altitude integrates ``h' = V sin(theta - alpha)`` on the trim heading.
    """

    def __init__(self, *, truth: TruthModel) -> None:
        self.truth = truth
        self.dt = truth.dt
        self.x = np.zeros(truth.A.shape[0])
        self.time_s = 0.0
        condition = truth.condition
        self._heading = math.radians(condition.heading_deg)
        self._longitudinal = truth.axis == "longitudinal"
        self._altitude_m = condition.altitude_m
        self._north_m = 0.0
        self._east_m = 0.0
        self._A, self._B = truth.A, truth.B
        self._A_sub, self._B_sub = discretize(truth.A_continuous, truth.B_continuous, truth.dt / SUBSTEPS)
        self.deflection = np.zeros(truth.B.shape[1])

    def model_state(self) -> np.ndarray:
        return self.x.copy()

    def step(self, *, surfaces_rad, on_substep: Callable[[AircraftState], None] | None = None) -> np.ndarray:
        u = np.asarray(surfaces_rad, dtype=float)
        self.deflection = u
        if on_substep is None:
            self._advance_track(self.x, self.dt)
            self.x = self._A @ self.x + self._B @ u
            self.time_s += self.dt
        else:
            x = self.x
            for _ in range(SUBSTEPS):
                self._advance_track(x, self.dt / SUBSTEPS)
                x = self._A_sub @ x + self._B_sub @ u
                self.time_s += self.dt / SUBSTEPS
                self.x = x
                on_substep(self.state())
        if not np.all(np.isfinite(self.x)):
            self.end_reason = f"non-finite {self.truth.axis} state at t = {self.time_s:.1f} s"
        return self.x.copy()

    def _advance_track(self, x: np.ndarray, dt: float) -> None:
        trim = self.truth.trim
        speed = trim.true_airspeed_m_s
        if self._longitudinal:
            speed += x[0]
            climb = math.sin(trim.theta_rad + x[3] - trim.alpha_rad - x[1])
            self._altitude_m += speed * climb * dt
            speed *= math.sqrt(max(0.0, 1.0 - climb * climb))
        else:
            bank = trim.phi_rad + x[3]
            self._heading += x[1] * math.cos(bank) / math.cos(trim.theta_rad) * dt
        self._north_m += speed * math.cos(self._heading) * dt
        self._east_m += speed * math.sin(self._heading) * dt

    def state(self) -> AircraftState:
        truth, trim, x = self.truth, self.truth.trim, self.x
        condition = truth.condition
        latitude = condition.latitude_deg + math.degrees(self._north_m / EARTH_RADIUS_M)
        longitude = condition.longitude_deg + math.degrees(
            self._east_m / (EARTH_RADIUS_M * math.cos(math.radians(condition.latitude_deg))))
        speed = trim.true_airspeed_m_s
        if self._longitudinal:
            airspeed = speed + x[0]
            path = trim.theta_rad + x[3] - trim.alpha_rad - x[1]
            ground, climb = airspeed * math.cos(path), airspeed * math.sin(path)
            return AircraftState(
                time_s=self.time_s, latitude_deg=latitude, longitude_deg=longitude, altitude_m=self._altitude_m,
                roll_rad=trim.phi_rad, pitch_rad=trim.theta_rad + x[3], yaw_rad=self._heading,
                roll_rate_rad_s=0.0, pitch_rate_rad_s=x[2], yaw_rate_rad_s=0.0, sideslip_rad=trim.beta_rad,
                alpha_rad=trim.alpha_rad + x[1], mach=trim.mach * airspeed / speed, airspeed_m_s=airspeed,
                groundspeed_m_s=ground, climb_rate_m_s=climb, throttle=trim.throttle,
                velocity_north_m_s=ground * math.cos(self._heading), velocity_east_m_s=ground * math.sin(self._heading),
                velocity_down_m_s=-climb, aileron_rad=0.0, rudder_rad=0.0,
                elevator_rad=trim.elevator_rad + float(self.deflection[0]),
            )
        return AircraftState(
            time_s=self.time_s, latitude_deg=latitude, longitude_deg=longitude, altitude_m=condition.altitude_m,
            roll_rad=trim.phi_rad + x[3], pitch_rad=trim.theta_rad, yaw_rad=self._heading,
            roll_rate_rad_s=x[0], pitch_rate_rad_s=0.0, yaw_rate_rad_s=x[1], sideslip_rad=trim.beta_rad + x[2],
            alpha_rad=trim.alpha_rad, mach=trim.mach, airspeed_m_s=speed, groundspeed_m_s=speed, climb_rate_m_s=0.0,
            throttle=trim.throttle, velocity_north_m_s=speed * math.cos(self._heading),
            velocity_east_m_s=speed * math.sin(self._heading), velocity_down_m_s=0.0,
            aileron_rad=float(self.deflection[0]), rudder_rad=float(self.deflection[1]), elevator_rad=trim.elevator_rad,
        )
