"""The nonlinear JSBSim aircraft as a plant."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from flightid.aircraft.flight import AircraftState, JSBSimFlight
from flightid.aircraft.truth_model import TruthModel
from flightid.testbed.plants.base import Plant

#: Leaving these bounds ends the run (the linear model means nothing there any more).
MAX_BANK_RAD = math.radians(80.0)
MAX_ALTITUDE_ERROR_M = 500.0
MAX_PITCH_CHANGE_RAD = math.radians(30.0)


class JSBSimPlant(Plant):
    """The JSBSim aircraft at its own 120 Hz inside each sample, the axis's inputs held, the other
    axis held at trim.

    The axis's states are returned as perturbations from trim; the full state is kept for records
    and telemetry. Fuel is frozen at trim so the trim point holds for the run.
    """

    def __init__(self, *, truth: TruthModel, turbulence_severity: int = 0, turbulence_wind_20ft_m_s: float = 15.0,
                 seed: int = 0) -> None:
        self.truth = truth
        self.dt = truth.dt
        self.flight = JSBSimFlight(condition=truth.condition, aircraft=truth.aircraft, airframe=truth.airframe,
                                   axis=truth.axis)
        self.deflection = self.flight.mean_deflection_rad
        if turbulence_severity > 0:
            # JSBSim's MIL-F-8785C (Dryden) turbulence, seeded for a repeatable draw.
            fdm = self.flight.fdm
            fdm["atmosphere/randomseed"] = seed
            fdm["atmosphere/turb-type"] = 3
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = turbulence_wind_20ft_m_s / 0.3048
            fdm["atmosphere/turbulence/milspec/severity"] = turbulence_severity

    def model_state(self) -> np.ndarray:
        return self.flight.model_state()

    def step(self, *, surfaces_rad, on_substep: Callable[[AircraftState], None] | None = None) -> np.ndarray:
        callback = None if on_substep is None else (lambda flight: on_substep(flight.state()))
        self.flight.step(surfaces_rad=surfaces_rad, duration_s=self.dt, on_substep=callback)
        self.deflection = self.flight.mean_deflection_rad
        x = self.flight.model_state()
        fdm = self.flight.fdm
        bank, altitude = fdm["attitude/phi-rad"], fdm["position/h-sl-meters"]
        pitch_change = fdm["attitude/theta-rad"] - self.flight.trim.theta_rad
        if not math.isfinite(float(x[0] + x[1] + x[2]) + bank + altitude):
            self.end_reason = f"non-finite JSBSim state at t = {self.flight.time_s:.1f} s"
        elif abs(bank) > MAX_BANK_RAD:
            self.end_reason = f"left the envelope: bank {math.degrees(bank):.0f} deg at t = {self.flight.time_s:.1f} s"
        elif abs(pitch_change) > MAX_PITCH_CHANGE_RAD:
            self.end_reason = (f"left the envelope: pitch {math.degrees(pitch_change):+.0f} deg from trim at "
                               f"t = {self.flight.time_s:.1f} s")
        elif abs(altitude - self.truth.condition.altitude_m) > MAX_ALTITUDE_ERROR_M:
            self.end_reason = f"left the envelope: altitude {altitude:.0f} m at t = {self.flight.time_s:.1f} s"
        return x

    def state(self) -> AircraftState:
        return self.flight.state()
