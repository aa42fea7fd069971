"""The closed loop's MAVLink link: an observer that turns the loop's records into telemetry."""

from __future__ import annotations

from collections.abc import Sequence

from flightid.aircraft.flight import AircraftState
from flightid.testbed.records import Event, SampleRecord
from flightid.testbed.scenario import Scenario
from flightid.testbed.telemetry.link import MavlinkTelemetry
from flightid.testbed.telemetry.stats import TelemetryStats


class TelemetryObserver:
    """Streams a run: the state at the plant's sub-step rate, estimates at each identification, events.

    Parameters
    ----------
    link : MavlinkTelemetry
        The open link; :meth:`close` closes it.
    parameter_names : sequence of str
        Names of the estimated unknowns, in the order of ``SampleRecord.parameters``.
    """

    def __init__(self, link: MavlinkTelemetry, *, parameter_names: Sequence[str]) -> None:
        self.link = link
        self.parameter_names = tuple(parameter_names)
        self.stats: TelemetryStats | None = None
        self.time_s = 0.0
        self._saturation_reported = False

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, *, parameter_names: Sequence[str], initial_state: AircraftState
    ) -> TelemetryObserver:
        """Open the link ``scenario.telemetry`` asks for, say what flies (a STATUSTEXT: the aircraft,
        its airframe, the condition and the axis) and send `initial_state`.

        The ground station's parameter list offers the sampling period (``FID_DT``), the
        identification interval (``FID_ELL``), the seed (``FID_SEED``) and ``SYSID_THISMAV``.

        Raises
        ------
        InputError
            The link cannot be opened (see :class:`MavlinkTelemetry`).
        """
        telemetry = scenario.telemetry
        parameters = {
            "FID_DT": scenario.timing.dt_s,
            "FID_ELL": float(scenario.timing.identification_every),
            "FID_SEED": float(scenario.flight.seed),
            "SYSID_THISMAV": float(telemetry.system_id),
        }
        link = MavlinkTelemetry(
            telemetry.mavlink or None,                 # a .tlog alone opens no socket
            system_id=telemetry.system_id,
            component_id=telemetry.component_id,
            tlog_path=telemetry.tlog or None,
            realtime=telemetry.realtime,
            parameters=parameters,
        )
        link.send_state(initial_state)
        flight, condition = scenario.flight, scenario.flight.condition     # (one STATUSTEXT: 50 characters)
        link.send_event(0.0, f"{flight.aircraft} {flight.airframe}, Mach {condition.mach:g}, "
                             f"{condition.altitude_m:g} m, {flight.axis}, {scenario.estimator.method}", severity="info")
        return cls(link, parameter_names=parameter_names)

    def on_substep(self, state: AircraftState) -> None:
        """Stream the aircraft state at one plant step."""
        self.link.send_state(state)

    def on_sample(self, record: SampleRecord) -> None:
        """Send the new estimates at an identification, and warn at the first saturated sample."""
        self.time_s = record.time_s
        if record.identified:
            self.link.send_parameters(
                record.time_s, self.parameter_names, record.parameters, tracking_error=record.tracking_error
            )
        if record.saturated and not self._saturation_reported:
            self._saturation_reported = True
            self.link.send_event(record.time_s, "control surface saturated", severity="warning")

    def on_event(self, event: Event) -> None:
        """Send what the loop noticed as a warning."""
        self.link.send_event(event.time_s, event.text, severity="warning")

    def close(self) -> None:
        """Send an "end of run" info event and close the link; safe to call twice."""
        if self.stats is None:
            self.link.send_event(self.time_s, "end of run", severity="info")
            self.stats = self.link.close()

    def report(self) -> dict:
        """The link's figures for ``summary.json`` (after :meth:`close`).

        Raises
        ------
        RuntimeError
            The observer is not closed yet.
        """
        stats = self.stats
        if stats is None:
            raise RuntimeError("TelemetryObserver.report() needs close() first")
        return {
            "summary": stats.summary(),
            "table": stats.table(),
            "messages_sent": stats.messages_sent,
            "send_errors": stats.send_errors,
            "first_error": stats.first_error,
            "tlog": str(stats.tlog_path) if stats.tlog_path else None,
        }
