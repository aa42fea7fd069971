"""The MAVLink 2 telemetry link of one simulated flight: encoder, socket, tlog, pace and parameters composed."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Self

from flightid.aircraft.flight import AircraftState
from flightid.errors import InputError
from flightid.testbed.telemetry.encoding import MessageEncoder, severity_level
from flightid.testbed.telemetry.pacing import RealtimePacer, StreamSchedule
from flightid.testbed.telemetry.parameters import ParameterSet
from flightid.testbed.telemetry.stats import TelemetryStats
from flightid.testbed.telemetry.tlog import TlogWriter
from flightid.testbed.telemetry.transport import (
    DEFAULT_URL,
    Address,
    NoTransport,
    SendErrors,
    UdpTransport,
    load_pymavlink,
    parse_url,
)


class MavlinkTelemetry:
    """A MAVLink 2 telemetry link for one simulated flight, with an optional .tlog.

    Use it as a context manager or call :meth:`close`, which returns the
    :class:`TelemetryStats` to report. Of what arrives, only parameter requests are acted
    on (PARAM_REQUEST_LIST, PARAM_REQUEST_READ; PARAM_SET is answered with the unchanged
    value); a ``udpin`` link also streams to whoever sent it anything valid, such as a
    ground station's HEARTBEAT. Each call reads at most 16 datagrams, without blocking.

    Parameters
    ----------
    url : str or None
        None: no socket, only the tlog. ``udpout:HOST:PORT`` (default :data:`DEFAULT_URL`) sends to the ground station
        listening on HOST:PORT and hears only that station. ``udpin:HOST:PORT`` listens
        there (port 0: any free port, see :attr:`local_address`) and streams to every
        ground station, at most 8, that has sent it a message.
    system_id, component_id : int
        MAVLink source ids, 1..255.
    tlog_path : Path or None
        Write every sent message here, stamped with the link's opening wall-clock time plus
        the *simulated* time, and flushed at every HEARTBEAT and event at a message boundary
        so that an interrupted run leaves a readable log (:class:`~.tlog.TlogWriter`).
    realtime : float
        0 runs as fast as possible; a factor > 0 sleeps in :meth:`send_state` so simulated
        time advances at `realtime` times the wall clock (1.0 for a live view), restarting
        the pace after a stall of over a second (:class:`~.pacing.RealtimePacer`).
    parameters : mapping of str to float or None
        The read-only parameter set offered to ground stations (at most 64 names of at most
        16 characters). Default ``{"SYSID_THISMAV": system_id}``.
    field_elevation_m : float
        Elevation of the home field; ``GLOBAL_POSITION_INT.relative_alt`` is the altitude above it.

    Raises
    ------
    InputError
        pymavlink is missing, the URL is not one of the forms above or cannot be opened, or
        the tlog cannot be created.
    """

    def __init__(
        self,
        url: str | None = DEFAULT_URL,
        *,
        system_id: int = 1,
        component_id: int = 1,
        tlog_path: Path | str | None = None,
        realtime: float = 0.0,
        parameters: Mapping[str, float] | None = None,
        field_elevation_m: float = 0.0,
    ) -> None:
        endpoint = None if url is None else parse_url(url)
        for label, value in (("system_id", system_id), ("component_id", component_id)):
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise InputError(f"MAVLink {label} must be an integer 1..255, got {value!r}")
        self._pacer = RealtimePacer(realtime)
        self._parameters = ParameterSet(
            {"SYSID_THISMAV": float(system_id)} if parameters is None else parameters,
            system_id=system_id,
            component_id=component_id,
        )
        mavutil, dialect = load_pymavlink()
        self._errors = SendErrors()
        self._transport = NoTransport() if endpoint is None else UdpTransport(
            endpoint,
            mavutil=mavutil,
            dialect=dialect,
            system_id=system_id,
            component_id=component_id,
            errors=self._errors,
        )
        try:
            self._tlog = TlogWriter(None if tlog_path is None else Path(tlog_path), errors=self._errors)
        except InputError:
            self._transport.close()
            raise
        self._encoder = MessageEncoder(
            dialect, system_id=system_id, component_id=component_id, field_elevation_m=field_elevation_m
        )
        self._schedule = StreamSchedule()
        self._time_s = 0.0
        self._sent: dict[str, int] = {}
        self._closed = False

    @property
    def local_address(self) -> Address | None:
        """The (host, port) the link's socket is bound to, or None if it has no port yet."""
        return self._transport.local_address

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def send_state(self, state: AircraftState) -> None:
        """Send what is due at the state's simulated time, answer requests, pace.

        Parameters
        ----------
        state : AircraftState
            The state at the current plant sub-step (any rate; streams are decimated by
            simulated time, so a 5 Hz plant sends ATTITUDE at 5 Hz). Non-finite state
            values are sent as zero or "unknown"; they never raise.

        Raises
        ------
        InputError
            The state's time is not finite.
        """
        self._check_open()
        if not math.isfinite(state.time_s):
            raise InputError(f"aircraft state time must be finite, got {state.time_s!r}")
        self._pacer.wait(state.time_s)
        for request, sender in self._transport.receive():
            for reply in self._parameters.answer(request, encoder=self._encoder):
                self._emit(reply, to=sender)
        self._time_s = state.time_s
        for name in self._schedule.due(state.time_s):
            self._emit(self._encoder.stream(name, state))
        self._tlog.flush_if_due()

    def send_parameters(
        self, time_s: float, names: Sequence[str], values: Iterable[float], tracking_error: float
    ) -> None:
        """Send NAMED_VALUE_FLOAT for each parameter estimate and one ``track_err``.

        Parameters
        ----------
        time_s : float
            Simulated time of the identification.
        names : sequence of str
            Names of at most 10 characters (``"a11"`` ... ``"b32"``).
        values : iterable of float
            One value per name.
        tracking_error : float
            The model-following tracking error, sent as ``track_err``.

        Raises
        ------
        InputError
            A name is too long or not ASCII, or names and values differ in length.
        """
        self._check_open()
        messages = self._encoder.named_values(time_s, names, values, tracking_error=tracking_error)
        self._time_s = max(self._time_s, time_s)
        self._emit_and_flush(messages)

    def send_event(self, time_s: float, text: str, severity: int | str = "info") -> None:
        """Send an event as STATUSTEXT.

        Text longer than 50 characters goes out as MAVLink 2 chunks (common ``id``, rising
        ``chunk_seq``) that QGroundControl and MAVProxy reassemble; beyond four chunks it is
        truncated with ``...``. Non-ASCII characters become ``?``.

        Parameters
        ----------
        time_s : float
            Simulated time of the event.
        text : str
            What happened, e.g. ``"adaptation kept the old gains"``.
        severity : int or str
            MAV_SEVERITY 0..7 or its name (``"warning"``, ``"MAV_SEVERITY_INFO"``, ...).

        Raises
        ------
        InputError
            Unknown severity.
        """
        self._check_open()
        messages = self._encoder.statustext(text, severity=severity_level(severity))
        self._time_s = max(self._time_s, time_s)
        self._emit_and_flush(messages)

    def close(self) -> TelemetryStats:
        """Flush and close the tlog and the socket; safe to call twice.

        Returns
        -------
        TelemetryStats
            Counts and the first error, for the caller to report once.
        """
        if not self._closed:
            self._closed = True
            self._tlog.close()
            self._transport.close()
        return TelemetryStats(
            messages_sent=dict(self._sent),
            messages_received=dict(self._transport.received),
            send_errors=self._errors.count,
            first_error=self._errors.first,
            tlog_path=self._tlog.path,
            simulated_time_s=self._time_s,
        )

    def _emit_and_flush(self, messages: list[Any]) -> None:
        for message in messages:
            self._emit(message)
        self._tlog.flush()

    def _emit(self, message: Any, *, to: Address | None = None) -> None:
        datagram = self._encoder.pack(message)
        kind = message.get_type()
        self._sent[kind] = self._sent.get(kind, 0) + 1
        self._tlog.append(datagram, kind=kind, time_s=self._time_s)
        self._transport.send(datagram, to=to)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the MAVLink telemetry link is closed")
