"""MAVLink message encoding: unit conversions, STATUSTEXT text, and each stream from an aircraft state.

Every conversion clamps to its field's range and sends a non-finite value as zero or the field's
"unknown" value, so a diverged simulation never raises here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from flightid.aircraft.flight import AircraftState
from flightid.errors import InputError

NAME_MAX_CHARS = 10
STATUSTEXT_CHARS = 50
STATUSTEXT_MAX_CHUNKS = 4

SEVERITIES = {
    name: level
    for level, name in enumerate(("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug"))
}
"""MAV_SEVERITY levels 0..7 by name."""


def finite_int(value: float, *, scale: float, low: int, high: int, missing: int) -> int:
    """``round(value * scale)`` clamped to a field's range; `missing` for NaN or infinity."""
    scaled = value * scale
    if not math.isfinite(scaled):
        return missing
    return min(high, max(low, round(scaled)))


def finite_float(value: float) -> float:
    """`value`, or 0.0 if it is not finite."""
    return value if math.isfinite(value) else 0.0


def e7(degrees: float, *, limit: float) -> int:
    """Degrees in units of 1e-7 degree, clamped to +-`limit` degrees."""
    return finite_int(degrees, scale=1e7, low=-int(limit * 1e7), high=int(limit * 1e7), missing=0)


def millimetres(metres: float) -> int:
    """Metres as an int32 of millimetres."""
    return finite_int(metres, scale=1000.0, low=-(2**31), high=2**31 - 1, missing=0)


def cm_int16(metres_per_second: float) -> int:
    """Metres per second as an int16 of centimetres per second."""
    return finite_int(metres_per_second, scale=100.0, low=-32768, high=32767, missing=0)


def centidegrees(degrees: float) -> int:
    """An angle as 0..35999 hundredths of a degree; 65535 ("unknown") if not finite."""
    if not math.isfinite(degrees):
        return 65535
    return round((degrees % 360.0) * 100.0) % 36000


def boot_ms(time_s: float) -> int:
    """Simulated time as ``time_boot_ms`` (uint32 milliseconds)."""
    return finite_int(time_s, scale=1000.0, low=0, high=2**32 - 1, missing=0)


def heading_deg(state: AircraftState) -> float:
    """The nose's true heading, 0 to 360 degrees clockwise from north."""
    return math.degrees(state.yaw_rad) % 360.0


def ascii_text(text: str) -> str:
    """`text` with every non-ASCII character replaced by ``?``."""
    return str(text).encode("ascii", errors="replace").decode("ascii")


def statustext_chunks(text: str) -> list[str]:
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


def severity_level(severity: int | str) -> int:
    """MAV_SEVERITY 0..7 from the level or its name (``"warning"``, ``"MAV_SEVERITY_INFO"``)."""
    if isinstance(severity, str):
        key = severity.strip().lower().removeprefix("mav_severity_")
        if key in SEVERITIES:
            return SEVERITIES[key]
    elif isinstance(severity, int) and 0 <= severity <= 7:
        return severity
    raise InputError(f"STATUSTEXT severity {severity!r} is not one of 0..7 or {', '.join(SEVERITIES)}")


class MessageEncoder:
    """Builds MAVLink 2 messages from one source and packs them in sequence.

    Parameters
    ----------
    dialect : module
        ``pymavlink.dialects.v20.common``.
    system_id, component_id : int
        MAVLink source ids.
    field_elevation_m : float
        Elevation of the home field; ``GLOBAL_POSITION_INT.relative_alt`` is the altitude above it.
    """

    def __init__(self, dialect: Any, *, system_id: int, component_id: int, field_elevation_m: float) -> None:
        self.dialect = dialect
        self.mav = dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.field_elevation_m = float(field_elevation_m)
        self._statustext_id = 0
        self._streams = {"HEARTBEAT": self._heartbeat, "SYS_STATUS": self._sys_status, "ATTITUDE": self._attitude,
                         "GPS_RAW_INT": self._gps_raw_int, "GLOBAL_POSITION_INT": self._global_position_int,
                         "VFR_HUD": self._vfr_hud}

    def pack(self, message: Any) -> bytes:
        """The datagram of `message`, with the next sequence number (``pack`` does not advance it)."""
        buffer = message.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buffer

    def stream(self, name: str, state: AircraftState) -> Any:
        """The stream message `name` (a key of ``STREAM_RATES_HZ``) for `state`."""
        return self._streams[name](state)

    def named_values(
        self, time_s: float, names: Sequence[str], values: Iterable[float], *, tracking_error: float
    ) -> list[Any]:
        """NAMED_VALUE_FLOAT for each (name, value) and one ``track_err``, all stamped `time_s`.

        Raises
        ------
        InputError
            A name is not 1..10 ASCII characters, or names and values differ in length.
        """
        values = [float(value) for value in values]
        if len(values) != len(names):
            raise InputError(f"{len(names)} parameter names but {len(values)} values")
        for name in names:
            if not (isinstance(name, str) and 0 < len(name) <= NAME_MAX_CHARS and name.isascii()):
                raise InputError(f"NAMED_VALUE_FLOAT name {name!r} must be 1..{NAME_MAX_CHARS} ASCII characters")
        time_boot_ms = boot_ms(time_s)
        return [
            self.mav.named_value_float_encode(time_boot_ms=time_boot_ms, name=name.encode("ascii"), value=value)
            for name, value in [*zip(names, values, strict=True), ("track_err", float(tracking_error))]
        ]

    def statustext(self, text: str, *, severity: int) -> list[Any]:
        """STATUSTEXT messages for `text`: one, or chunks with a common non-zero ``id``."""
        pieces = statustext_chunks(ascii_text(text))
        if len(pieces) == 1:
            chunk_id = 0
        else:
            self._statustext_id = self._statustext_id % 65535 + 1
            chunk_id = self._statustext_id
        return [
            self.mav.statustext_encode(severity=severity, text=piece.encode("ascii"), id=chunk_id, chunk_seq=index)
            for index, piece in enumerate(pieces)
        ]

    def _heartbeat(self, state: AircraftState) -> Any:
        d = self.dialect
        return self.mav.heartbeat_encode(
            type=d.MAV_TYPE_FIXED_WING,
            autopilot=d.MAV_AUTOPILOT_GENERIC,
            base_mode=d.MAV_MODE_FLAG_SAFETY_ARMED | d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            custom_mode=0,
            system_status=d.MAV_STATE_ACTIVE,
        )

    def _sys_status(self, state: AircraftState) -> Any:
        d = self.dialect
        sensors = (
            d.MAV_SYS_STATUS_SENSOR_3D_GYRO
            | d.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | d.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | d.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
            | d.MAV_SYS_STATUS_SENSOR_GPS
        )
        return self.mav.sys_status_encode(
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

    def _gps_raw_int(self, state: AircraftState) -> Any:
        course_deg = math.degrees(math.atan2(state.velocity_east_m_s, state.velocity_north_m_s))
        return self.mav.gps_raw_int_encode(
            time_usec=finite_int(state.time_s, scale=1e6, low=0, high=2**64 - 1, missing=0),
            fix_type=self.dialect.GPS_FIX_TYPE_3D_FIX,
            lat=e7(state.latitude_deg, limit=90.0),
            lon=e7(state.longitude_deg, limit=180.0),
            alt=millimetres(state.altitude_m),
            eph=100,
            epv=150,
            vel=finite_int(state.groundspeed_m_s, scale=100.0, low=0, high=65534, missing=65535),
            cog=centidegrees(course_deg),
            satellites_visible=12,
        )

    def _global_position_int(self, state: AircraftState) -> Any:
        return self.mav.global_position_int_encode(
            time_boot_ms=boot_ms(state.time_s),
            lat=e7(state.latitude_deg, limit=90.0),
            lon=e7(state.longitude_deg, limit=180.0),
            alt=millimetres(state.altitude_m),
            relative_alt=millimetres(state.altitude_m - self.field_elevation_m),
            vx=cm_int16(state.velocity_north_m_s),
            vy=cm_int16(state.velocity_east_m_s),
            vz=cm_int16(state.velocity_down_m_s),
            hdg=centidegrees(heading_deg(state)),
        )

    def _attitude(self, state: AircraftState) -> Any:
        return self.mav.attitude_encode(
            time_boot_ms=boot_ms(state.time_s),
            roll=finite_float(state.roll_rad),
            pitch=finite_float(state.pitch_rad),
            yaw=math.remainder(state.yaw_rad, 2.0 * math.pi) if math.isfinite(state.yaw_rad) else 0.0,
            rollspeed=finite_float(state.roll_rate_rad_s),
            pitchspeed=finite_float(state.pitch_rate_rad_s),
            yawspeed=finite_float(state.yaw_rate_rad_s),
        )

    def _vfr_hud(self, state: AircraftState) -> Any:
        heading = heading_deg(state)
        return self.mav.vfr_hud_encode(
            airspeed=finite_float(state.airspeed_m_s),
            groundspeed=finite_float(state.groundspeed_m_s),
            heading=int(heading % 360.0) if math.isfinite(heading) else 0,
            throttle=finite_int(state.throttle, scale=100.0, low=0, high=100, missing=0),
            alt=finite_float(state.altitude_m),
            climb=finite_float(state.climb_rate_m_s),
        )
