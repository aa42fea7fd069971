"""MAVLink 2 telemetry to ground tools (QGroundControl, MAVProxy) and .tlog recording.

The simulation calls :meth:`MavlinkTelemetry.send_state` at every plant sub-step; the link
decimates by *simulated* time to the usual autopilot stream rates, answers a ground station's
parameter requests from a small read-only set, optionally paces the simulation to the wall
clock, and writes every message it sends to a .tlog that ``mavlogdump.py`` and MAVExplorer
read. Network trouble (no listener, refused port, any send error) never raises and never
slows the simulation: it is counted and returned once, in :class:`TelemetryStats`.

pymavlink is an optional dependency (``pip install 'flightid[mavlink]'``) and is imported
only when a link is opened.

Watch a run with ``mavproxy.py --master=udpin:127.0.0.1:14550`` or QGroundControl, which
listens on UDP 14550 by default.
"""

from __future__ import annotations

import math
import re
import socket
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from flightid.errors import InputError

__all__ = [
    "DEFAULT_URL",
    "STREAM_RATES_HZ",
    "FlightSample",
    "MavlinkTelemetry",
    "TelemetryStats",
]

DEFAULT_URL = "udpout:127.0.0.1:14550"
"""Where QGroundControl and ``mavproxy.py --master=udpin:127.0.0.1:14550`` listen."""

STREAM_RATES_HZ: Mapping[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 10.0,
    "GLOBAL_POSITION_INT": 10.0,
    "ATTITUDE": 25.0,
    "VFR_HUD": 10.0,
}
"""Message rates per second of simulated time, in the order a due set is sent."""

URL_FORMS = (
    "udpout:HOST:PORT (send to a ground station listening there, e.g. "
    f"{DEFAULT_URL}) or udpin:HOST:PORT (listen there and stream to the ground stations "
    "that send to it)"
)

NAME_MAX_CHARS = 10
STATUSTEXT_CHARS = 50
STATUSTEXT_MAX_CHUNKS = 4
PARAM_ID_MAX_CHARS = 16
MAX_PARAMETERS = 64
MAX_DATAGRAMS_PER_CALL = 16
MAX_PEERS = 8
TLOG_FLUSH_BYTES = 16384
PACING_MAX_LAG_S = 1.0

SEVERITIES = {
    "emergency": 0,
    "alert": 1,
    "critical": 2,
    "error": 3,
    "warning": 4,
    "notice": 5,
    "info": 6,
    "debug": 7,
}

_URL_PATTERN = re.compile(r"^(udpout|udpin):([^:\s]+):(\d{1,5})$")
_EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class FlightSample:
    """The aircraft state at one instant, in the units MAVLink ground tools show.

    Parameters
    ----------
    time_s : float
        Simulated time since the start of the run (becomes ``time_boot_ms``).
    latitude_deg, longitude_deg : float
        Geodetic position (WGS-84 degrees).
    altitude_m : float
        Altitude above mean sea level.
    roll_rad, pitch_rad, yaw_rad : float
        Euler angles; yaw is the true heading of the nose.
    roll_rate_rad_s, pitch_rate_rad_s, yaw_rate_rad_s : float
        Body rates p, q, r.
    airspeed_m_s, groundspeed_m_s : float
        True airspeed and ground speed.
    heading_deg : float
        Heading, 0 to 360 degrees, clockwise from true north.
    climb_rate_m_s : float
        Rate of climb (positive up).
    throttle : float
        Throttle command, 0 to 1.
    velocity_north_m_s, velocity_east_m_s, velocity_down_m_s : float
        Inertial velocity in the local NED frame.
    """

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
    airspeed_m_s: float
    groundspeed_m_s: float
    heading_deg: float
    climb_rate_m_s: float
    throttle: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float


@dataclass(frozen=True)
class TelemetryStats:
    """What a link did, returned by :meth:`MavlinkTelemetry.close`.

    Parameters
    ----------
    messages_sent : dict of str to int
        Messages encoded, written to the tlog and handed to the socket, by type. A message
        whose datagram failed is counted here and in `send_errors`.
    messages_received : dict of str to int
        Messages decoded from the network, by type (``BAD_DATA`` for undecodable bytes),
        including the ignored ones.
    send_errors : int
        Failed socket operations (a refused port shows up as ``ConnectionRefusedError``
        on a later send or receive) and tlog write failures.
    first_error : str or None
        The first of those errors, as one line.
    tlog_path : Path or None
        The .tlog written, if any.
    simulated_time_s : float
        Simulated time of the last sample sent.
    """

    messages_sent: dict[str, int]
    messages_received: dict[str, int]
    send_errors: int
    first_error: str | None
    tlog_path: Path | None
    simulated_time_s: float

    @property
    def total_sent(self) -> int:
        """Total number of messages sent."""
        return sum(self.messages_sent.values())

    def summary(self) -> str:
        """One line for the end-of-run report."""
        line = f"MAVLink: {self.total_sent} messages sent over {self.simulated_time_s:.1f} s"
        if self.messages_received:
            line += f", {sum(self.messages_received.values())} received"
        if self.tlog_path is not None:
            line += f", log {self.tlog_path}"
        if self.send_errors:
            line += f"; {self.send_errors} send errors, first: {self.first_error}"
        return line


def _load_pymavlink() -> tuple[Any, Any]:
    try:
        from pymavlink import mavutil
        # Encode and decode with the MAVLink 2 dialect module itself rather than through
        # mavutil's process-wide dialect: that one is chosen by the MAVLINK20 environment
        # variable when mavutil is *first imported* (by anyone), and is switched again by
        # any connection that hears MAVLink 2, so setting the variable here could be too
        # late or could change other code's links. mavutil only opens the socket.
        from pymavlink.dialects.v20 import common
    except ImportError as error:
        raise InputError(
            "MAVLink telemetry needs pymavlink: pip install 'flightid[mavlink]'"
            f" ({error})"
        ) from None
    return mavutil, common


def _parse_url(url: str) -> tuple[str, str, int]:
    match = _URL_PATTERN.match(url) if isinstance(url, str) else None
    if match is None:
        raise InputError(f"MAVLink URL {url!r} is not supported; expected {URL_FORMS}")
    mode, host, port_text = match.groups()
    port = int(port_text)
    lowest = 0 if mode == "udpin" else 1
    if not lowest <= port <= 65535:
        raise InputError(
            f"MAVLink URL {url!r}: port {port} is out of range {lowest}..65535;"
            f" expected {URL_FORMS}"
        )
    return mode, host, port


def _finite_int(value: float, *, scale: float, low: int, high: int, missing: int) -> int:
    """``round(value * scale)`` clamped to a field's range; `missing` for NaN or infinity."""
    scaled = value * scale
    if not math.isfinite(scaled):
        return missing
    return min(high, max(low, int(round(scaled))))


def _e7(degrees: float, *, limit: float) -> int:
    return _finite_int(degrees, scale=1e7, low=-int(limit * 1e7), high=int(limit * 1e7), missing=0)


def _millimetres(metres: float) -> int:
    return _finite_int(metres, scale=1000.0, low=-(2**31), high=2**31 - 1, missing=0)


def _cm_int16(metres_per_second: float) -> int:
    return _finite_int(metres_per_second, scale=100.0, low=-32768, high=32767, missing=0)


def _finite_float(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def _ascii(text: str) -> str:
    return str(text).encode("ascii", errors="replace").decode("ascii")


def _chunks(text: str) -> list[str]:
    """Split a STATUSTEXT into 50-character chunks, truncating with '...' if too long."""
    limit = STATUSTEXT_CHARS * STATUSTEXT_MAX_CHUNKS
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    pieces = [text[i : i + STATUSTEXT_CHARS] for i in range(0, len(text), STATUSTEXT_CHARS)]
    if not pieces:
        return [""]
    if len(pieces) > 1 and len(pieces[-1]) == STATUSTEXT_CHARS:
        # A receiver reassembles until a chunk holds a NUL; a full last chunk has none.
        pieces.append("")
    return pieces


def _severity(severity: int | str) -> int:
    if isinstance(severity, str):
        key = severity.strip().lower().removeprefix("mav_severity_")
        if key in SEVERITIES:
            return SEVERITIES[key]
    elif isinstance(severity, int) and 0 <= severity <= 7:
        return severity
    raise InputError(
        f"STATUSTEXT severity {severity!r} is not one of 0..7 or {', '.join(SEVERITIES)}"
    )


class _Schedule:
    """Which streams are due: one per slot of a grid of simulated time, per stream."""

    def __init__(self, rates_hz: Mapping[str, float]) -> None:
        self._rates_hz = dict(rates_hz)
        self._last_slot: dict[str, int] = {}

    def due(self, time_s: float) -> list[str]:
        names = []
        for name, rate_hz in self._rates_hz.items():
            # The tolerance keeps t = 24 * (1 / 120) s from falling short of the 0.2 s slot.
            slot = math.floor(time_s * rate_hz + 1e-6)
            if self._last_slot.get(name) != slot:
                self._last_slot[name] = slot
                names.append(name)
        return names


class MavlinkTelemetry:
    """A MAVLink 2 telemetry link for one simulated flight, with an optional .tlog.

    Use it as a context manager or call :meth:`close`, which returns the
    :class:`TelemetryStats` to report. Of what arrives, only parameter requests are acted
    on (PARAM_REQUEST_LIST, PARAM_REQUEST_READ; PARAM_SET is answered with the unchanged
    value); a ``udpin`` link also streams to whoever sent it anything valid, such as a
    ground station's HEARTBEAT. Each call reads at most 16 datagrams, without blocking.

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT`` (default :data:`DEFAULT_URL`) sends to the ground station
        listening on HOST:PORT and hears only that station. ``udpin:HOST:PORT`` listens
        there (port 0: any free port, see :attr:`local_address`) and streams to every
        ground station, at most 8, that has sent it a message.
    system_id, component_id : int
        MAVLink source ids, 1..255.
    tlog_path : Path or None
        Write every sent message here, each after an 8-byte big-endian timestamp in
        microseconds since the Unix epoch: the wall-clock time at which the link was opened
        plus the sample's *simulated* time, so the log's time axis is simulated time
        whatever the realtime factor. The file is flushed at every HEARTBEAT and event,
        always at a message boundary, so an interrupted run leaves a readable log.
    realtime : float
        0 runs as fast as possible; a factor > 0 sleeps in :meth:`send_state` so simulated
        time advances at `realtime` times the wall clock (1.0 for a live view). After a
        stall of more than a second the pace restarts from the current sample rather than
        catching up.
    parameters : mapping of str to float or None
        The read-only parameter set offered to ground stations (at most 64 names of at most
        16 characters). Default ``{"SYSID_THISMAV": system_id}``.
    field_elevation_m : float
        Elevation of the home field; ``GLOBAL_POSITION_INT.relative_alt`` is the altitude
        above it.

    Raises
    ------
    InputError
        pymavlink is missing, the URL is not one of the forms above or cannot be opened, or
        the tlog cannot be created.
    """

    def __init__(
        self,
        url: str = DEFAULT_URL,
        *,
        system_id: int = 1,
        component_id: int = 1,
        tlog_path: Path | str | None = None,
        realtime: float = 0.0,
        parameters: Mapping[str, float] | None = None,
        field_elevation_m: float = 0.0,
    ) -> None:
        mode, host, port = _parse_url(url)
        for label, value in (("system_id", system_id), ("component_id", component_id)):
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise InputError(f"MAVLink {label} must be an integer 1..255, got {value!r}")
        if not (isinstance(realtime, (int, float)) and math.isfinite(realtime) and realtime >= 0):
            raise InputError(f"realtime factor must be a number >= 0, got {realtime!r}")
        self._parameters = self._check_parameters(
            {"SYSID_THISMAV": float(system_id)} if parameters is None else parameters
        )

        mavutil, common = _load_pymavlink()
        self._dialect = common
        self._url = url
        self._system_id = system_id
        self._component_id = component_id
        self._realtime = float(realtime)
        self._field_elevation_m = float(field_elevation_m)
        self._listening = mode == "udpin"
        self._destination: tuple[str, int] | None = None
        if not self._listening:
            try:
                self._destination = (socket.gethostbyname(host), port)
            except OSError as error:
                raise InputError(
                    f"MAVLink URL {url!r}: cannot resolve host {host!r} ({error})"
                ) from None
        try:
            self._connection = mavutil.mavlink_connection(
                url, source_system=system_id, source_component=component_id
            )
        except (OSError, ValueError) as error:
            raise InputError(
                f"cannot open MAVLink link {url!r}: {error}; expected {URL_FORMS}"
            ) from None
        self._errors = 0
        self._first_error: str | None = None
        # mavudp.write swallows every socket error, so the link does its own I/O on the
        # non-blocking socket in order to count them.
        self._socket: socket.socket = self._connection.port
        self._socket.setblocking(False)
        self._peers: list[tuple[str, int]] = []
        self._connected = False
        if self._destination is not None:
            # A connected UDP socket hears only its ground station, and is the only kind
            # to which Linux reports an ICMP port unreachable (as ConnectionRefusedError).
            try:
                self._socket.connect(self._destination)
                self._connected = True
            except OSError as error:
                self._record_error(error, f"connecting to {host}:{port}")

        self._encoder = common.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._decoder = common.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._decoder.robust_parsing = True

        self._tlog_path = None if tlog_path is None else Path(tlog_path)
        self._tlog = None
        self._tlog_buffer = bytearray()
        self._flush_pending = False
        if self._tlog_path is not None:
            try:
                self._tlog = open(self._tlog_path, "wb", buffering=0)  # noqa: SIM115
            except OSError as error:
                self._connection.close()
                raise InputError(f"cannot create tlog {str(self._tlog_path)!r}: {error}") from None
        self._epoch_us = int(time.time() * 1e6)

        self._schedule = _Schedule(STREAM_RATES_HZ)
        self._statustext_id = 0
        self._time_s = 0.0
        self._pace_anchor: tuple[float, float] | None = None
        self._sent: dict[str, int] = {}
        self._received: dict[str, int] = {}
        self._closed = False

    @staticmethod
    def _check_parameters(parameters: Mapping[str, float]) -> dict[str, float]:
        checked = {}
        for name, value in parameters.items():
            valid = isinstance(name, str) and name.isascii() and 0 < len(name) <= PARAM_ID_MAX_CHARS
            if not valid:
                raise InputError(
                    f"MAVLink parameter name {name!r} must be 1..{PARAM_ID_MAX_CHARS}"
                    " ASCII characters"
                )
            try:
                checked[name] = float(value)
            except (TypeError, ValueError):
                raise InputError(f"MAVLink parameter {name} = {value!r} is not a number") from None
        if len(checked) > MAX_PARAMETERS:
            raise InputError(f"at most {MAX_PARAMETERS} MAVLink parameters, got {len(checked)}")
        return checked

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The (host, port) the link's socket is bound to, or None if it has no port yet."""
        try:
            host, port = self._socket.getsockname()[:2]
        except OSError:
            return None
        return None if port == 0 else (host, port)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    def __enter__(self) -> MavlinkTelemetry:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- outbound ------------------------------------------------------------------------

    def send_state(self, sample: FlightSample) -> None:
        """Send what is due at the sample's simulated time, answer requests, pace.

        Parameters
        ----------
        sample : FlightSample
            The state at the current plant sub-step (any rate; streams are decimated by
            simulated time, so a 5 Hz plant sends ATTITUDE at 5 Hz). Non-finite state
            values are sent as zero or "unknown"; they never raise.

        Raises
        ------
        InputError
            The sample time is not finite.
        """
        self._check_open()
        if not math.isfinite(sample.time_s):
            raise InputError(f"flight sample time must be finite, got {sample.time_s!r}")
        self._pace(sample.time_s)
        self._service_inbound()
        self._time_s = sample.time_s
        for name in self._schedule.due(sample.time_s):
            self._emit(self._encode_stream(name, sample))
        if self._flush_pending or len(self._tlog_buffer) >= TLOG_FLUSH_BYTES:
            self._flush_tlog()

    def send_parameters(
        self,
        time_s: float,
        names: Sequence[str],
        values: Iterable[float],
        tracking_error: float,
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
        values = [float(value) for value in values]
        if len(values) != len(names):
            raise InputError(f"{len(names)} parameter names but {len(values)} values")
        for name in names:
            if not (isinstance(name, str) and 0 < len(name) <= NAME_MAX_CHARS and name.isascii()):
                raise InputError(
                    f"NAMED_VALUE_FLOAT name {name!r} must be 1..{NAME_MAX_CHARS} ASCII characters"
                )
        boot_ms = self._boot_ms(time_s)
        self._time_s = max(self._time_s, time_s)
        for name, value in [*zip(names, values), ("track_err", float(tracking_error))]:
            self._emit(
                self._encoder.named_value_float_encode(
                    time_boot_ms=boot_ms, name=name.encode("ascii"), value=value
                ),
            )
        self._flush_tlog()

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
        level = _severity(severity)
        pieces = _chunks(_ascii(text))
        if len(pieces) == 1:
            chunk_id = 0
        else:
            self._statustext_id = self._statustext_id % 65535 + 1
            chunk_id = self._statustext_id
        self._time_s = max(self._time_s, time_s)
        for index, piece in enumerate(pieces):
            self._emit(
                self._encoder.statustext_encode(
                    severity=level, text=piece.encode("ascii"), id=chunk_id, chunk_seq=index
                ),
            )
        self._flush_tlog()

    def close(self) -> TelemetryStats:
        """Flush and close the tlog and the socket; safe to call twice.

        Returns
        -------
        TelemetryStats
            Counts and the first error, for the caller to report once.
        """
        if not self._closed:
            self._closed = True
            self._flush_tlog()
            if self._tlog is not None:
                try:
                    self._tlog.close()
                except OSError as error:
                    self._record_error(error, "closing the tlog")
            try:
                self._connection.close()
            except OSError:
                pass
        return TelemetryStats(
            messages_sent=dict(self._sent),
            messages_received=dict(self._received),
            send_errors=self._errors,
            first_error=self._first_error,
            tlog_path=self._tlog_path,
            simulated_time_s=self._time_s,
        )

    # -- encoding ------------------------------------------------------------------------

    def _boot_ms(self, time_s: float) -> int:
        return _finite_int(time_s, scale=1000.0, low=0, high=2**32 - 1, missing=0)

    def _encode_stream(self, name: str, s: FlightSample) -> Any:
        mav = self._encoder
        d = self._dialect
        if name == "ATTITUDE":
            return mav.attitude_encode(
                time_boot_ms=self._boot_ms(s.time_s),
                roll=_finite_float(s.roll_rad),
                pitch=_finite_float(s.pitch_rad),
                yaw=math.remainder(s.yaw_rad, 2.0 * math.pi) if math.isfinite(s.yaw_rad) else 0.0,
                rollspeed=_finite_float(s.roll_rate_rad_s),
                pitchspeed=_finite_float(s.pitch_rate_rad_s),
                yawspeed=_finite_float(s.yaw_rate_rad_s),
            )
        if name == "GLOBAL_POSITION_INT":
            return mav.global_position_int_encode(
                time_boot_ms=self._boot_ms(s.time_s),
                lat=_e7(s.latitude_deg, limit=90.0),
                lon=_e7(s.longitude_deg, limit=180.0),
                alt=_millimetres(s.altitude_m),
                relative_alt=_millimetres(s.altitude_m - self._field_elevation_m),
                vx=_cm_int16(s.velocity_north_m_s),
                vy=_cm_int16(s.velocity_east_m_s),
                vz=_cm_int16(s.velocity_down_m_s),
                hdg=self._centidegrees(s.heading_deg),
            )
        if name == "VFR_HUD":
            return mav.vfr_hud_encode(
                airspeed=_finite_float(s.airspeed_m_s),
                groundspeed=_finite_float(s.groundspeed_m_s),
                heading=int(s.heading_deg % 360.0) if math.isfinite(s.heading_deg) else 0,
                throttle=_finite_int(s.throttle, scale=100.0, low=0, high=100, missing=0),
                alt=_finite_float(s.altitude_m),
                climb=_finite_float(s.climb_rate_m_s),
            )
        if name == "GPS_RAW_INT":
            course_deg = math.degrees(math.atan2(s.velocity_east_m_s, s.velocity_north_m_s))
            return mav.gps_raw_int_encode(
                time_usec=_finite_int(s.time_s, scale=1e6, low=0, high=2**64 - 1, missing=0),
                fix_type=d.GPS_FIX_TYPE_3D_FIX,
                lat=_e7(s.latitude_deg, limit=90.0),
                lon=_e7(s.longitude_deg, limit=180.0),
                alt=_millimetres(s.altitude_m),
                eph=100,
                epv=150,
                vel=_finite_int(s.groundspeed_m_s, scale=100.0, low=0, high=65534, missing=65535),
                cog=self._centidegrees(course_deg),
                satellites_visible=12,
            )
        if name == "HEARTBEAT":
            return mav.heartbeat_encode(
                type=d.MAV_TYPE_FIXED_WING,
                autopilot=d.MAV_AUTOPILOT_GENERIC,
                base_mode=d.MAV_MODE_FLAG_SAFETY_ARMED | d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                custom_mode=0,
                system_status=d.MAV_STATE_ACTIVE,
            )
        if name == "SYS_STATUS":
            sensors = (
                d.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | d.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | d.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | d.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
                | d.MAV_SYS_STATUS_SENSOR_GPS
            )
            return mav.sys_status_encode(
                onboard_control_sensors_present=sensors,
                onboard_control_sensors_enabled=sensors,
                onboard_control_sensors_health=sensors,
                load=0,
                voltage_battery=65535,
                current_battery=-1,
                battery_remaining=-1,
                drop_rate_comm=0,
                errors_comm=0,
                errors_count1=0,
                errors_count2=0,
                errors_count3=0,
                errors_count4=0,
            )
        raise AssertionError(f"no encoder for stream {name}")

    @staticmethod
    def _centidegrees(degrees: float) -> int:
        if not math.isfinite(degrees):
            return 65535
        return int(round((degrees % 360.0) * 100.0)) % 36000

    # -- transport -----------------------------------------------------------------------

    def _emit(self, message: Any, *, to: tuple[str, int] | None = None) -> None:
        buffer = message.pack(self._encoder)
        self._encoder.seq = (self._encoder.seq + 1) % 256
        kind = message.get_type()
        self._sent[kind] = self._sent.get(kind, 0) + 1
        if self._tlog is not None:
            # mavutil's tlog reader takes the low two bits of the timestamp as a link id.
            offset_us = _finite_int(self._time_s, scale=1e6, low=0, high=2**62, missing=0)
            stamp_us = (self._epoch_us + offset_us) & ~3
            self._tlog_buffer += struct.pack(">Q", stamp_us)
            self._tlog_buffer += buffer
        if kind == "HEARTBEAT":
            self._flush_pending = True
        if to is not None:
            targets: Sequence[tuple[str, int]] = (to,)
        elif self._destination is not None:
            targets = (self._destination,)
        else:
            targets = self._peers
        for target in targets:
            try:
                if self._connected:
                    self._socket.send(buffer)
                else:
                    self._socket.sendto(buffer, target)
            except OSError as error:
                self._record_error(error, f"sending to {target[0]}:{target[1]}")

    def _flush_tlog(self) -> None:
        self._flush_pending = False
        if self._tlog is None or not self._tlog_buffer:
            return
        try:
            self._tlog.write(bytes(self._tlog_buffer))
        except OSError as error:
            self._record_error(error, f"writing tlog {self._tlog_path}; tlog closed")
            try:
                self._tlog.close()
            except OSError:
                pass
            self._tlog = None
        self._tlog_buffer.clear()

    def _record_error(self, error: BaseException, context: str) -> None:
        self._errors += 1
        if self._first_error is None:
            hint = ""
            if isinstance(error, ConnectionRefusedError):
                hint = " (no ground station listening?)"
            self._first_error = f"{type(error).__name__} {context}: {error}{hint}"

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the MAVLink telemetry link is closed")

    def _pace(self, time_s: float) -> None:
        if self._realtime <= 0.0:
            return
        now = time.monotonic()
        if self._pace_anchor is None:
            self._pace_anchor = (now, time_s)
            return
        wall0, sim0 = self._pace_anchor
        target = wall0 + (time_s - sim0) / self._realtime
        if target > now:
            time.sleep(target - now)
        elif now - target > PACING_MAX_LAG_S or time_s < sim0:
            self._pace_anchor = (now, time_s)

    # -- inbound -------------------------------------------------------------------------

    def _service_inbound(self) -> None:
        for _ in range(MAX_DATAGRAMS_PER_CALL):
            try:
                data, sender = self._socket.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:
                # A refused earlier send is reported here as often as on the next send.
                self._record_error(error, "on the MAVLink socket")
                return
            try:
                messages = self._decoder.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - pymavlink raises MAVError, struct.error, ...
                messages = []
                self._received["BAD_DATA"] = self._received.get("BAD_DATA", 0) + 1
            for message in messages:
                self._handle(message, sender)

    def _handle(self, message: Any, sender: tuple[str, int]) -> None:
        kind = message.get_type()
        self._received[kind] = self._received.get(kind, 0) + 1
        if kind == "BAD_DATA":
            return
        if self._listening and sender not in self._peers and len(self._peers) < MAX_PEERS:
            self._peers.append(sender)
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return
        if not self._addressed_to_us(message):
            return
        names = list(self._parameters)
        if kind == "PARAM_REQUEST_LIST":
            for index in range(len(names)):
                self._send_param(index, to=sender)
        elif kind == "PARAM_REQUEST_READ":
            if message.param_index >= 0:
                index = message.param_index if message.param_index < len(names) else None
            else:
                index = names.index(message.param_id) if message.param_id in names else None
            if index is not None:
                self._send_param(index, to=sender)
        elif kind == "PARAM_SET" and message.param_id in self._parameters:
            self._send_param(names.index(message.param_id), to=sender)

    def _addressed_to_us(self, message: Any) -> bool:
        return message.target_system in (0, self._system_id) and message.target_component in (
            0,
            self._component_id,
        )

    def _send_param(self, index: int, *, to: tuple[str, int] | None) -> None:
        name = list(self._parameters)[index]
        self._emit(
            self._encoder.param_value_encode(
                param_id=name.encode("ascii"),
                param_value=self._parameters[name],
                param_type=self._dialect.MAV_PARAM_TYPE_REAL32,
                param_count=len(self._parameters),
                param_index=index,
            ),
            to=to,
        )
