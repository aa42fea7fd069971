"""MAVLink telemetry: a real pymavlink receiver on loopback decodes a synthetic flight."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from udp_ports import free_udp_port

from flightid.aircraft.flight import AircraftState
from flightid.errors import InputError
from flightid.testbed.records import Event, SampleRecord
from flightid.testbed.scenario import Scenario
from flightid.testbed.telemetry import (
    DEFAULT_URL,
    STREAM_RATES_HZ,
    MavlinkTelemetry,
    TelemetryObserver,
    TelemetryStats,
)

mavutil = pytest.importorskip("pymavlink.mavutil")

# Edwards AFB (KEDW), runway 04R/22L threshold area; field elevation 702 m.
FIELD_LAT_DEG = 34.9054
FIELD_LON_DEG = -117.8839
FIELD_ELEVATION_M = 702.0
ALTITUDE_M = 3000.0
AIRSPEED_M_S = 200.0
SAMPLE_HZ = 120
FLIGHT_S = 12.0
PARAMETER_NAMES = ["a11", "a12", "a13", "a21", "a22", "a23", "b11", "b12", "b21", "b22", "b31", "b32"]
LONG_EVENT = "end of run: adaptation kept the old gains twice; saturation 3 times; no estimator fault"
WAIT_S = 2.0


def circle(duration_s: float, *, rate_hz: int = SAMPLE_HZ) -> list[AircraftState]:
    """A gentle banking circle at 3000 m near the field, roll varying so time matters."""
    g = 9.80665
    samples = []
    lat, lon, heading = FIELD_LAT_DEG, FIELD_LON_DEG, 0.0
    dt = 1.0 / rate_hz
    for n in range(round(duration_s * rate_hz) + 1):
        t = n * dt
        roll = 0.35 + 0.05 * math.sin(0.7 * t)
        turn_rate = g * math.tan(roll) / AIRSPEED_M_S
        vn, ve = AIRSPEED_M_S * math.cos(heading), AIRSPEED_M_S * math.sin(heading)
        samples.append(
            AircraftState(
                time_s=t,
                latitude_deg=lat,
                longitude_deg=lon,
                altitude_m=ALTITUDE_M + 2.0 * math.sin(0.3 * t),
                roll_rad=roll,
                pitch_rad=0.04,
                yaw_rad=heading,
                roll_rate_rad_s=0.035 * math.cos(0.7 * t),
                pitch_rate_rad_s=turn_rate * math.sin(roll),
                yaw_rate_rad_s=turn_rate * math.cos(roll),
                sideslip_rad=0.0,
                alpha_rad=0.04,
                mach=AIRSPEED_M_S / 328.6,
                airspeed_m_s=AIRSPEED_M_S,
                groundspeed_m_s=AIRSPEED_M_S,
                climb_rate_m_s=0.6 * math.cos(0.3 * t),
                throttle=0.62,
                velocity_north_m_s=vn,
                velocity_east_m_s=ve,
                velocity_down_m_s=-0.6 * math.cos(0.3 * t),
                aileron_rad=0.0,
                rudder_rad=0.0,
                elevator_rad=-0.02,
            )
        )
        lat += math.degrees(vn * dt / 6_371_000.0)
        lon += math.degrees(ve * dt / (6_371_000.0 * math.cos(math.radians(lat))))
        heading += turn_rate * dt
    return samples


def drain(connection, into: list, *, max_messages: int = 10_000) -> None:
    """Take every message already waiting, without blocking."""
    for _ in range(max_messages):
        message = connection.recv_match(blocking=False)
        if message is None:
            return
        if message.get_type() != "BAD_DATA":
            into.append(message)


def at_least(count: int, kind: str):
    """A `wait_for` predicate: `count` messages of type `kind` have arrived."""
    return lambda got: sum(m.get_type() == kind for m in got) >= count


def wait_for(connection, into: list, predicate, *, timeout_s: float = WAIT_S, pump=None) -> bool:
    """Receive until `predicate(into)` holds or `timeout_s` passes; `pump()` runs each turn."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pump is not None:
            pump()
        drain(connection, into)
        if predicate(into):
            return True
        connection.select(0.01)
    return predicate(into)


def forget_mavlink20(patch: pytest.MonkeyPatch) -> None:
    # setenv records the original state (even "unset") for teardown; delenv starts clean.
    patch.setenv("MAVLINK20", "1")
    patch.delenv("MAVLINK20")


@pytest.fixture()
def mavlink20(monkeypatch):
    """Undo MAVLINK20, which a receiver sets process-wide on its first MAVLink 2 packet."""
    forget_mavlink20(monkeypatch)
    yield


@pytest.fixture()
def receiver(mavlink20):
    """A ground station listening on an ephemeral loopback port."""
    connection = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    yield connection, connection.port.getsockname()[1]
    connection.close()


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """One 12 s flight streamed to a receiver and to a tlog, with estimates and events."""
    with pytest.MonkeyPatch.context() as patch:
        forget_mavlink20(patch)
        tlog_path = tmp_path_factory.mktemp("telemetry") / "flight.tlog"
        rx = mavutil.mavlink_connection("udpin:127.0.0.1:0")
        port = rx.port.getsockname()[1]
        samples = circle(FLIGHT_S)
        received: list = []
        estimates = {}
        link = MavlinkTelemetry(
            f"udpout:127.0.0.1:{port}",
            system_id=1,
            component_id=1,
            tlog_path=tlog_path,
            realtime=0.0,
            parameters={"FID_DT": 0.2},
            field_elevation_m=FIELD_ELEVATION_M,
        )
        for n, sample in enumerate(samples):
            link.send_state(sample)
            if n % (SAMPLE_HZ * 4) == 0 and n > 0:
                values = [0.01 * k + sample.time_s for k in range(len(PARAMETER_NAMES))]
                estimates[round(sample.time_s * 1000)] = values
                link.send_parameters(sample.time_s, PARAMETER_NAMES, values, tracking_error=0.02)
            # The receiver reads as the link sends so its socket buffer never overflows.
            drain(rx, received)
        link.send_event(samples[-1].time_s, "saturation: elevator", severity="warning")
        link.send_event(samples[-1].time_s, LONG_EVENT, severity="info")
        stats = link.close()
        expected = sum(stats.messages_sent.values())
        wait_for(rx, received, lambda got: len(got) >= expected)
        rx.close()
        yield {
            "samples": samples,
            "received": received,
            "stats": stats,
            "tlog_path": tlog_path,
            "estimates": estimates,
        }


def read_tlog(path: Path) -> list:
    log = mavutil.mavlink_connection(str(path))
    messages = []
    for _ in range(100_000):
        message = log.recv_match()
        if message is None:
            break
        messages.append(message)
    log.close()
    return messages


@pytest.mark.network
def test_every_message_type_arrives_as_mavlink2(flight):
    kinds = Counter(message.get_type() for message in flight["received"])
    for kind in (
        "HEARTBEAT",
        "SYS_STATUS",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "VFR_HUD",
        "GPS_RAW_INT",
        "NAMED_VALUE_FLOAT",
        "STATUSTEXT",
    ):
        assert kinds[kind] > 0, kind
    assert all(message.get_msgbuf()[0] == 0xFD for message in flight["received"])
    assert all(
        (message.get_srcSystem(), message.get_srcComponent()) == (1, 1) for message in flight["received"]
    )
    assert dict(kinds) == flight["stats"].messages_sent
    assert flight["stats"].send_errors == 0
    assert flight["stats"].first_error is None


@pytest.mark.network
def test_heartbeat_is_an_armed_active_fixed_wing(flight):
    mavlink = mavutil.mavlink
    beats = [m for m in flight["received"] if m.get_type() == "HEARTBEAT"]
    for beat in beats:
        assert beat.type == mavlink.MAV_TYPE_FIXED_WING
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert beat.system_status == mavlink.MAV_STATE_ACTIVE
    gps = [m for m in flight["received"] if m.get_type() == "GPS_RAW_INT"]
    assert all(m.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX for m in gps)


@pytest.mark.network
def test_rates_per_simulated_second(flight):
    """Per whole simulated second: tlog stamps time every message, time_boot_ms the timed ones."""
    stamped = read_tlog(flight["tlog_path"])
    start = stamped[0]._timestamp
    rates = {
        "HEARTBEAT": 1,
        "SYS_STATUS": 1,
        "ATTITUDE": 25,
        "GLOBAL_POSITION_INT": 10,
        "VFR_HUD": 10,
        "GPS_RAW_INT": 10,
    }
    for kind, rate in rates.items():
        per_second = Counter(int(m._timestamp - start + 1e-3) for m in stamped if m.get_type() == kind)
        for second in range(int(FLIGHT_S)):
            assert abs(per_second[second] - rate) <= 1, (kind, second, per_second[second])
    for kind in ("ATTITUDE", "GLOBAL_POSITION_INT"):
        per_second = Counter(m.time_boot_ms // 1000 for m in flight["received"] if m.get_type() == kind)
        for second in range(int(FLIGHT_S)):
            assert abs(per_second[second] - rates[kind]) <= 1, (kind, second)


@pytest.mark.network
def test_attitude_matches_the_sample_at_its_time(flight):
    samples = flight["samples"]
    attitudes = [m for m in flight["received"] if m.get_type() == "ATTITUDE"]
    assert len(attitudes) >= 25 * FLIGHT_S
    for message in attitudes:
        sample = samples[round(message.time_boot_ms / 1000 * SAMPLE_HZ)]
        assert message.roll == pytest.approx(sample.roll_rad, abs=1e-6)
        assert message.pitch == pytest.approx(sample.pitch_rad, abs=1e-6)
        assert message.yaw == pytest.approx(math.remainder(sample.yaw_rad, 2 * math.pi), abs=1e-6)
        assert message.rollspeed == pytest.approx(sample.roll_rate_rad_s, abs=1e-6)


@pytest.mark.network
def test_position_is_at_3000_m_near_the_field(flight):
    positions = [m for m in flight["received"] if m.get_type() == "GLOBAL_POSITION_INT"]
    for message in positions:
        assert message.alt == pytest.approx(ALTITUDE_M * 1000, abs=5_000)
        assert message.relative_alt == pytest.approx((ALTITUDE_M - FIELD_ELEVATION_M) * 1000, abs=5_000)
        assert abs(message.lat / 1e7 - FIELD_LAT_DEG) < 0.1
        assert abs(message.lon / 1e7 - FIELD_LON_DEG) < 0.1
        assert 0 <= message.hdg < 36000
    assert positions[-1].lat > positions[0].lat
    samples = flight["samples"]
    for message in positions:
        sample = samples[round(message.time_boot_ms / 1000 * SAMPLE_HZ)]
        assert message.hdg == round(math.degrees(sample.yaw_rad) % 360.0 * 100) % 36000
    hud = [m for m in flight["received"] if m.get_type() == "VFR_HUD"]
    assert all(m.airspeed == pytest.approx(AIRSPEED_M_S) and m.throttle == 62 for m in hud)


@pytest.mark.network
def test_named_value_floats_carry_every_estimate_and_the_tracking_error(flight):
    named = [m for m in flight["received"] if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert len(named) == len(flight["estimates"]) * (len(PARAMETER_NAMES) + 1)
    by_time: dict[int, dict[str, float]] = {}
    for message in named:
        by_time.setdefault(message.time_boot_ms, {})[message.name] = message.value
    assert set(by_time) == set(flight["estimates"])
    for time_ms, values in flight["estimates"].items():
        assert list(by_time[time_ms]) == [*PARAMETER_NAMES, "track_err"]
        assert [by_time[time_ms][name] for name in PARAMETER_NAMES] == pytest.approx(values, rel=1e-6)
        assert by_time[time_ms]["track_err"] == pytest.approx(0.02)


@pytest.mark.network
def test_long_statustext_goes_out_in_chunks_that_reassemble(flight):
    texts = [m for m in flight["received"] if m.get_type() == "STATUSTEXT"]
    assert texts[0].text == "saturation: elevator" and texts[0].id == 0
    assert texts[0].severity == mavutil.mavlink.MAV_SEVERITY_WARNING
    chunks = texts[1:]
    assert len(chunks) == 2
    assert len({m.id for m in chunks}) == 1 and chunks[0].id != 0
    assert [m.chunk_seq for m in chunks] == [0, 1]
    assert "".join(m.text for m in chunks) == LONG_EVENT


@pytest.mark.network
def test_tlog_reads_back_the_same_messages_in_order(flight):
    logged = read_tlog(flight["tlog_path"])
    received = flight["received"]
    def identity(m):
        return m.get_type(), m.get_seq()

    assert [identity(m) for m in logged] == [identity(m) for m in received]
    assert [m.get_msgbuf() for m in logged] == [m.get_msgbuf() for m in received]
    stamps = [m._timestamp for m in logged]
    assert stamps == sorted(stamps)
    assert abs(stamps[0] - time.time()) < 3600
    assert stamps[-1] - stamps[0] == pytest.approx(FLIGHT_S, abs=1e-3)
    start = stamps[0]
    for message in logged:
        if message.get_type() == "ATTITUDE":
            assert message._timestamp - start == pytest.approx(message.time_boot_ms / 1000, abs=1e-3)


@pytest.mark.network
def test_an_interrupted_run_leaves_a_readable_tlog(receiver, tmp_path):
    _rx, port = receiver
    tlog_path = tmp_path / "interrupted.tlog"
    link = MavlinkTelemetry(f"udpout:127.0.0.1:{port}", tlog_path=tlog_path)
    for sample in circle(2.5):
        link.send_state(sample)
    logged = read_tlog(tlog_path)
    assert [m.get_type() for m in logged].count("HEARTBEAT") == 3
    assert logged[-1].get_type() == "VFR_HUD"
    assert max(m.time_boot_ms for m in logged if m.get_type() == "ATTITUDE") == 2000
    assert sum(link.close().messages_sent.values()) > len(logged)


@pytest.mark.network
def test_a_ground_station_calling_a_listening_link_gets_the_stream_and_parameters(mavlink20):
    link = MavlinkTelemetry(
        "udpin:127.0.0.1:0", parameters={"FID_DT": 0.2, "FID_SIGMA": 1.5, "SYSID_THISMAV": 1}
    )
    samples = iter(circle(20.0))
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{link.local_address[1]}", source_system=255)
    def pump() -> None:
        link.send_state(next(samples))

    try:
        gcs.mav.param_request_list_send(1, 1)
        values: list = []
        assert wait_for(gcs, values, at_least(3, "PARAM_VALUE"), pump=pump)
        params = {
            m.param_id: (m.param_value, m.param_index, m.param_count)
            for m in values
            if m.get_type() == "PARAM_VALUE"
        }
        assert params["FID_DT"] == (pytest.approx(0.2), 0, 3)
        assert params["FID_SIGMA"] == (1.5, 1, 3)
        assert params["SYSID_THISMAV"] == (1.0, 2, 3)

        values.clear()
        gcs.mav.param_request_read_send(1, 1, b"FID_SIGMA", -1)
        gcs.mav.param_request_read_send(1, 1, b"", 2)
        gcs.mav.param_set_send(1, 1, b"FID_DT", 9.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        assert wait_for(gcs, values, at_least(3, "PARAM_VALUE"), pump=pump)
        replies = [(m.param_id, m.param_value) for m in values if m.get_type() == "PARAM_VALUE"]
        assert replies == [("FID_SIGMA", 1.5), ("SYSID_THISMAV", 1.0), ("FID_DT", pytest.approx(0.2))]
        assert wait_for(gcs, values, at_least(1, "ATTITUDE"), pump=pump)
    finally:
        gcs.close()
    stats = link.close()
    assert stats.messages_received == {"PARAM_REQUEST_LIST": 1, "PARAM_REQUEST_READ": 2, "PARAM_SET": 1}
    assert stats.messages_sent["PARAM_VALUE"] == 6
    assert stats.send_errors == 0


@pytest.mark.network
def test_a_sending_link_hears_only_its_own_ground_station(receiver):
    _rx, port = receiver
    link = MavlinkTelemetry(f"udpout:127.0.0.1:{port}")
    samples = iter(circle(20.0))
    def pump() -> None:
        link.send_state(next(samples))

    pump()
    stranger = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{link.local_address[1]}", source_system=200
    )
    try:
        stranger.mav.param_request_list_send(1, 1)
        heard: list = []
        wait_for(stranger, heard, lambda got: bool(got), timeout_s=0.3, pump=pump)
        assert heard == []
    finally:
        stranger.close()
    assert link.close().messages_received == {}


@pytest.mark.network
def test_the_listening_ground_station_can_ask_for_parameters_and_nothing_else_is_obeyed(receiver):
    rx, port = receiver
    link = MavlinkTelemetry(f"udpout:127.0.0.1:{port}")
    samples = iter(circle(20.0))
    got: list = []
    def pump() -> None:
        link.send_state(next(samples))

    assert wait_for(rx, got, at_least(1, "HEARTBEAT"), pump=pump)
    rx.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    rx.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    rx.mav.param_request_list_send(1, 1)
    rx.mav.param_request_list_send(7, 1)  # another vehicle's request
    got.clear()
    assert wait_for(rx, got, at_least(1, "PARAM_VALUE"), pump=pump)
    for _ in range(10):
        link.send_state(next(samples))
    drain(rx, got)
    params = [m for m in got if m.get_type() == "PARAM_VALUE"]
    assert [(m.param_id, m.param_value) for m in params] == [("SYSID_THISMAV", 1.0)]
    assert not any(m.get_type() == "COMMAND_ACK" for m in got)
    stats = link.close()
    assert stats.messages_received == {"HEARTBEAT": 1, "COMMAND_LONG": 1, "PARAM_REQUEST_LIST": 2}


@pytest.mark.network
def test_nobody_listening_never_raises_and_counts_errors(tmp_path):
    port = free_udp_port()
    tlog_path = tmp_path / "unheard.tlog"
    link = MavlinkTelemetry(f"udpout:127.0.0.1:{port}", tlog_path=tlog_path)
    samples = circle(2.0)
    for sample in samples:
        link.send_state(sample)
    link.send_parameters(2.0, ["a11"], [1.0], tracking_error=0.1)
    link.send_event(2.0, "end of run")
    stats = link.close()
    assert stats.send_errors > 0
    assert "ConnectionRefusedError" in stats.first_error and f"127.0.0.1:{port}" in stats.first_error
    assert stats.messages_sent["ATTITUDE"] == 51
    assert "send errors" in stats.summary()
    assert len(read_tlog(tlog_path)) == sum(stats.messages_sent.values())


@pytest.mark.network
def test_realtime_pacing_holds_simulated_time_to_the_wall_clock(receiver):
    _rx, port = receiver
    link = MavlinkTelemetry(f"udpout:127.0.0.1:{port}", realtime=20.0)
    started = time.monotonic()
    for sample in circle(2.0):
        link.send_state(sample)
    elapsed = time.monotonic() - started
    link.close()
    assert elapsed >= 0.095


@pytest.mark.network
def test_a_5_hz_plant_is_decimated_by_simulated_time(receiver, tmp_path):
    _rx, port = receiver
    tlog_path = tmp_path / "slow.tlog"
    with MavlinkTelemetry(f"udpout:127.0.0.1:{port}", tlog_path=tlog_path) as link:
        for sample in circle(10.0, rate_hz=5):
            link.send_state(sample)
    kinds = Counter(m.get_type() for m in read_tlog(tlog_path))
    assert kinds["HEARTBEAT"] == 11 and kinds["SYS_STATUS"] == 11
    assert kinds["ATTITUDE"] == kinds["GLOBAL_POSITION_INT"] == kinds["VFR_HUD"] == 51


@pytest.mark.network
def test_a_diverged_state_is_sent_without_raising(receiver):
    rx, port = receiver
    good = circle(0.1)[-1]
    bad = dataclasses.replace(
        good,
        time_s=1.0,
        latitude_deg=math.nan,
        altitude_m=math.inf,
        roll_rad=math.nan,
        yaw_rad=math.nan,
        velocity_north_m_s=1e9,
    )
    got: list = []
    with MavlinkTelemetry(f"udpout:127.0.0.1:{port}") as link:
        link.send_state(bad)
        with pytest.raises(InputError, match="finite"):
            link.send_state(dataclasses.replace(good, time_s=math.nan))
    kinds = ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD")
    assert wait_for(rx, got, lambda got: all(at_least(1, kind)(got) for kind in kinds))
    position = next(m for m in got if m.get_type() == "GLOBAL_POSITION_INT")
    assert (position.lat, position.alt, position.vx, position.hdg) == (0, 0, 32767, 65535)
    attitude = next(m for m in got if m.get_type() == "ATTITUDE")
    assert (attitude.roll, attitude.yaw) == (0.0, 0.0)
    hud = next(m for m in got if m.get_type() == "VFR_HUD")
    assert (hud.heading, hud.alt) == (0, 0.0)


@pytest.mark.parametrize(
    "url",
    [
        "tcp:127.0.0.1:5760",
        "udpout:127.0.0.1",
        "udpout:127.0.0.1:99999",
        "udpout:127.0.0.1:0",
        "/dev/ttyUSB0",
        "14550",
        "",
    ],
)
def test_a_bad_url_names_itself_and_the_expected_forms(url):
    with pytest.raises(InputError, match="udpout:HOST:PORT") as raised:
        MavlinkTelemetry(url)
    assert repr(url) in str(raised.value)


@pytest.mark.network
def test_bad_parameters_and_tlog_paths_are_input_errors(tmp_path):
    with pytest.raises(InputError, match=r"1\.\.16"):
        MavlinkTelemetry(DEFAULT_URL, parameters={"A_PARAMETER_NAME_TOO_LONG": 1.0})
    with pytest.raises(InputError, match="tlog"):
        MavlinkTelemetry(DEFAULT_URL, tlog_path=tmp_path / "missing" / "x.tlog")


@pytest.mark.network
def test_bad_call_arguments_are_input_errors(receiver):
    _rx, port = receiver
    with MavlinkTelemetry(f"udpout:127.0.0.1:{port}") as link:
        with pytest.raises(InputError, match="10"):
            link.send_parameters(0.0, ["a_long_name_"], [1.0], tracking_error=0.0)
        with pytest.raises(InputError, match="values"):
            link.send_parameters(0.0, ["a11", "a12"], [1.0], tracking_error=0.0)
        with pytest.raises(InputError, match="severity"):
            link.send_event(0.0, "x", severity="loud")
    assert link.closed
    assert isinstance(link.close(), TelemetryStats)


def test_missing_pymavlink_is_a_clear_input_error(monkeypatch):
    for name in ("pymavlink", "pymavlink.mavutil", "pymavlink.dialects.v20.common"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(InputError, match=r"pip install 'flightid\[mavlink\]'"):
        MavlinkTelemetry(DEFAULT_URL)


def test_stats_table_lists_messages_by_type_received_errors_and_the_tlog():
    stats = TelemetryStats(
        messages_sent={"HEARTBEAT": 13, "ATTITUDE": 301, "NAMED_VALUE_FLOAT": 39},
        messages_received={"PARAM_REQUEST_LIST": 1, "BAD_DATA": 2},
        send_errors=2,
        first_error="ConnectionRefusedError sending to 127.0.0.1:9: refused (no ground station listening?)",
        tlog_path=Path("runs/flight.tlog"),
        simulated_time_s=12.0,
    )
    lines = stats.table().splitlines()
    assert lines[0] == "MAVLink telemetry over 12.0 s of simulated time"
    rows = {line.split()[0]: line for line in lines[1:]}
    assert rows["sent"].split()[-1] == "353"
    sent_rows = [["ATTITUDE", "301"], ["HEARTBEAT", "13"], ["NAMED_VALUE_FLOAT", "39"]]
    assert [line.split() for line in lines[2:5]] == sent_rows
    assert rows["received"].split()[-1] == "3"
    assert [line.split() for line in lines[6:8]] == [["BAD_DATA", "2"], ["PARAM_REQUEST_LIST", "1"]]
    assert rows["send"].split() == ["send", "errors", "2"]
    assert rows["first"].endswith(stats.first_error)
    assert rows["tlog"].split() == ["tlog", str(Path("runs/flight.tlog"))]
    counts = lines[1:9]
    assert len({len(line) for line in counts}) == 1, "counts are right-aligned in one column"
    assert rows["first"].index(stats.first_error) == rows["tlog"].index("runs"), "texts start in one column"


def test_stats_table_of_a_quiet_link_says_none():
    stats = TelemetryStats(
        messages_sent={}, messages_received={}, send_errors=0, first_error=None, tlog_path=None, simulated_time_s=0.0
    )
    assert [line.split() for line in stats.table().splitlines()[1:]] == [
        ["sent", "0"],
        ["received", "0"],
        ["send", "errors", "0"],
        ["tlog", "none"],
    ]


@pytest.mark.network
def test_stats_table_of_a_flight_counts_every_type_sent(flight):
    table = flight["stats"].table()
    for kind, count in flight["stats"].messages_sent.items():
        assert any(line.split() == [kind, str(count)] for line in table.splitlines()), kind
    assert str(flight["tlog_path"]) in table
    assert set(STREAM_RATES_HZ) <= set(flight["stats"].messages_sent)


def test_importing_the_package_does_not_import_pymavlink():
    code = "import sys, flightid.testbed.telemetry; print('pymavlink' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def record(k: int, *, identified: bool, saturated: bool) -> SampleRecord:
    time_s = 0.2 * k
    return SampleRecord(
        k=k,
        time_s=time_s,
        row=np.zeros(4),
        saturated=saturated,
        identified=identified,
        parameters=np.array([1.0, -2.0, 3.0]) * k,
        tracking_error=0.01 * k,
    )


@pytest.mark.network
def test_the_observer_streams_states_estimates_events_and_reports(receiver, tmp_path):
    rx, port = receiver
    tlog_path = tmp_path / "run.tlog"
    scenario = Scenario().replace(
        telemetry={"mavlink": f"udpout:127.0.0.1:{port}", "tlog": str(tlog_path), "system_id": 3, "component_id": 4},
        flight={"seed": 7},
    )
    names = ("a11", "a12", "b11")
    states = iter(circle(20.0))
    observer = TelemetryObserver.from_scenario(scenario, parameter_names=names, initial_state=next(states))
    def pump() -> None:
        observer.on_substep(next(states))

    got: list = []
    assert wait_for(rx, got, at_least(1, "HEARTBEAT"), pump=pump)
    assert got[0].get_type() == "HEARTBEAT" and got[0].get_srcSystem() == 3 and got[0].get_srcComponent() == 4
    with pytest.raises(RuntimeError, match="close"):
        observer.report()

    rx.mav.param_request_list_send(3, 4)
    assert wait_for(rx, got, at_least(4, "PARAM_VALUE"), pump=pump)
    params = {m.param_id: m.param_value for m in got if m.get_type() == "PARAM_VALUE"}
    assert params == {"FID_DT": pytest.approx(0.2), "FID_ELL": 2.0, "FID_SEED": 7.0, "SYSID_THISMAV": 3.0}

    got.clear()
    observer.on_sample(record(1, identified=False, saturated=False))
    observer.on_sample(record(2, identified=True, saturated=True))
    observer.on_sample(record(3, identified=True, saturated=True))
    observer.on_event(Event(time_s=0.6, text="estimator reset"))
    observer.close()
    observer.close()
    assert wait_for(rx, got, at_least(3, "STATUSTEXT"))
    told = [m for m in got if m.get_type() in ("NAMED_VALUE_FLOAT", "STATUSTEXT")]
    named = [(m.time_boot_ms, m.name, m.value) for m in told if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert named == [
        (400, "a11", 2.0), (400, "a12", -4.0), (400, "b11", 6.0), (400, "track_err", pytest.approx(0.02)),
        (600, "a11", 3.0), (600, "a12", -6.0), (600, "b11", 9.0), (600, "track_err", pytest.approx(0.03)),
    ]
    kinds = [m.get_type() for m in told]
    assert kinds == ["NAMED_VALUE_FLOAT"] * 4 + ["STATUSTEXT"] + ["NAMED_VALUE_FLOAT"] * 4 + ["STATUSTEXT"] * 2
    warning, info = mavutil.mavlink.MAV_SEVERITY_WARNING, mavutil.mavlink.MAV_SEVERITY_INFO
    texts = [(m.text, m.severity) for m in told if m.get_type() == "STATUSTEXT"]
    assert texts == [("control surface saturated", warning), ("estimator reset", warning), ("end of run", info)]

    report = observer.report()
    assert set(report) == {"summary", "table", "messages_sent", "send_errors", "first_error", "tlog"}
    assert report["messages_sent"]["STATUSTEXT"] == 4 and report["messages_sent"]["NAMED_VALUE_FLOAT"] == 8
    assert report["messages_sent"]["PARAM_VALUE"] == 4
    assert (report["send_errors"], report["first_error"], report["tlog"]) == (0, None, str(tlog_path))
    assert report["summary"] == observer.stats.summary()
    logged = read_tlog(tlog_path)
    assert [m.get_type() for m in logged].count("STATUSTEXT") == 4
    # The first says what flies, for the ground station's log.
    first = next(m for m in logged if m.get_type() == "STATUSTEXT")
    assert (first.text, first.severity) == ("f16 bare, Mach 0.9, 3000 m, lateral, ekf", info)
    assert observer.link.closed
