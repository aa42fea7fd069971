"""The closed loop's MAVLink link: an observer that turns loop values into telemetry."""

from __future__ import annotations

import math

import numpy as np

from flightid.aircraft.flight import AircraftState
from flightid.testbed.scenario import Scenario
from flightid.testbed.telemetry import DEFAULT_URL, FlightSample, MavlinkTelemetry


def flight_sample(state: AircraftState) -> FlightSample:
    """The telemetry view of a full aircraft state."""
    return FlightSample(
        time_s=state.time_s, latitude_deg=state.latitude_deg, longitude_deg=state.longitude_deg,
        altitude_m=state.altitude_m, roll_rad=state.roll_rad, pitch_rad=state.pitch_rad, yaw_rad=state.yaw_rad,
        roll_rate_rad_s=state.roll_rate_rad_s, pitch_rate_rad_s=state.pitch_rate_rad_s,
        yaw_rate_rad_s=state.yaw_rate_rad_s, airspeed_m_s=state.airspeed_m_s, groundspeed_m_s=state.groundspeed_m_s,
        heading_deg=math.degrees(state.yaw_rad) % 360.0, climb_rate_m_s=state.climb_rate_m_s, throttle=state.throttle,
        velocity_north_m_s=state.velocity_north_m_s, velocity_east_m_s=state.velocity_east_m_s,
        velocity_down_m_s=state.velocity_down_m_s,
    )


class TelemetryObserver:
    """Streams the run: state at the plant's sub-step rate, estimates at each identification, events."""

    def __init__(self, link: MavlinkTelemetry) -> None:
        self.link = link
        self.stats = None
        self.time_s = 0.0
        self._saturation_reported = False

    @classmethod
    def from_scenario(cls, scenario: Scenario, loop) -> "TelemetryObserver":
        telemetry = scenario.telemetry
        parameters = {"FID_DT": scenario.timing.dt_s, "FID_ELL": float(scenario.timing.identification_every),
                      "FID_SEED": float(scenario.flight.seed), "SYSID_THISMAV": float(telemetry.system_id)}
        link = MavlinkTelemetry(telemetry.mavlink or DEFAULT_URL, system_id=telemetry.system_id,
                                component_id=telemetry.component_id, tlog_path=telemetry.tlog or None,
                                realtime=telemetry.realtime, parameters=parameters)
        link.send_state(flight_sample(loop.plant.state()))
        return cls(link)

    def on_substep(self, loop, state: AircraftState) -> None:
        self.link.send_state(flight_sample(state))

    def on_sample(self, loop, k: int) -> None:
        self.time_s = loop.time_s
        if loop.command.saturated.any() and not self._saturation_reported:
            self._saturation_reported = True
            self.link.send_event(loop.time_s, "control surface saturated", "warning")

    def on_identification(self, loop, k: int) -> None:
        tracking_error = float(loop.x[0] - loop.x_model[0])
        self.link.send_parameters(loop.time_s, loop.structure.names, np.asarray(loop.estimate.q, dtype=float),
                                  tracking_error)

    def on_event(self, loop, k: int, text: str) -> None:
        self.link.send_event(loop.time_s, text, "warning")

    def close(self) -> None:
        if self.stats is None:
            self.link.send_event(self.time_s, "end of run", "info")
            self.stats = self.link.close()

    def report(self) -> dict:
        stats = self.stats
        return {"summary": stats.summary(), "messages_sent": stats.messages_sent, "send_errors": stats.send_errors,
                "first_error": stats.first_error, "tlog": str(stats.tlog_path) if stats.tlog_path else None}
