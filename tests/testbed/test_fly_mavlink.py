"""``flightid fly --mavlink``: a real pymavlink receiver on loopback decodes the flight."""

import socket
import threading
import time

import numpy as np
import pytest

from flightid.cli import main

pytest.importorskip("pymavlink")

pytestmark = [pytest.mark.network, pytest.mark.jsbsim]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class GroundStation(threading.Thread):
    """Reads the stream while the flight runs, as a ground station would (bounded in count and time)."""

    def __init__(self, connection, limit: int = 20_000, idle_s: float = 1.0) -> None:
        super().__init__(daemon=True)
        self.connection, self.limit, self.idle_s = connection, limit, idle_s
        self.messages, self.done = [], threading.Event()

    def run(self) -> None:
        idle_since = None
        while len(self.messages) < self.limit:
            message = self.connection.recv_match(blocking=True, timeout=0.05)
            if message is None:
                if self.done.is_set():
                    idle_since = idle_since or time.monotonic()
                    if time.monotonic() - idle_since > self.idle_s:
                        return
                continue
            idle_since = None
            if message.get_type() != "BAD_DATA":
                self.messages.append(message)


def test_fly_streams_the_jsbsim_flight_and_records_a_tlog(tmp_path, monkeypatch):
    # A MAVLink 2 ground station from the first packet (mavutil reads this when it parses).
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    port = free_udp_port()
    receiver = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    tlog = tmp_path / "flight.tlog"
    out = tmp_path / "run"
    station = GroundStation(receiver)
    station.start()
    try:
        # Paced at 4x real time: at full speed a loaded machine's receiver thread fell behind the
        # burst and the socket dropped datagrams (85 of 100 ATTITUDE in a fresh clone's run).
        code = main(["fly", "--duration", "4", "--mavlink", f"udpout:127.0.0.1:{port}", "--realtime", "4",
                     "--tlog", str(tlog), "--out", str(out)])
        station.done.set()
        station.join(timeout=30)
        received = station.messages
    finally:
        receiver.close()
    assert code == 0
    types = {m.get_type() for m in received}
    assert {"HEARTBEAT", "SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "GPS_RAW_INT",
            "NAMED_VALUE_FLOAT"} <= types
    attitude = [m for m in received if m.get_type() == "ATTITUDE"]
    assert 4 * 25 - 2 <= len(attitude) <= 4 * 25 + 3
    positions = [m for m in received if m.get_type() == "GLOBAL_POSITION_INT"]
    assert all(abs(m.alt / 1000.0 - 3000.0) < 20.0 for m in positions)
    names = {m.name for m in received if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert {"a11", "a13", "b11", "b32", "track_err"} <= names

    # ATTITUDE roll at a sample time matches the history's true bank (trim bank added back).
    history = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    import json

    trim_phi = json.loads((out / "summary.json").read_text())
    by_ms = {m.time_boot_ms: m.roll for m in attitude}
    matched = 0
    for t, phi in zip(history["time_s"], history["true_phi"], strict=True):
        ms = int(round(t * 1000))
        if ms in by_ms:
            matched += 1
            assert by_ms[ms] == pytest.approx(phi, abs=np.radians(0.5))
    assert matched >= 10
    assert trim_phi["telemetry"]["send_errors"] == 0

    # The .tlog holds the same messages in the same order.
    log = mavutil.mavlink_connection(str(tlog))
    logged = []
    while (message := log.recv_match()) is not None:
        if message.get_type() != "BAD_DATA":
            logged.append((message.get_type(), message.get_msgbuf()))
    log.close()
    # (The receiver here may miss the closing "end of run" STATUSTEXT sent as the link closes;
    # the telemetry tests check STATUSTEXT over the live link.)
    logged_types = [t for t, _ in logged]
    assert logged_types[: len(received)] == [m.get_type() for m in received]
    assert logged_types[-1] == "STATUSTEXT" and len(received) >= len(logged) - 1


def test_a_tlog_alone_opens_no_socket(tmp_path, monkeypatch):
    # (--tlog without --mavlink streamed to udpout:127.0.0.1:14550 all the same)
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    try:
        station = mavutil.mavlink_connection("udpin:127.0.0.1:14550")
    except OSError:
        pytest.skip("port 14550 is taken on this machine")
    try:
        tlog = tmp_path / "flight.tlog"
        assert main(["fly", "--plant", "linear", "--duration", "3", "--tlog", str(tlog), "--out",
                     str(tmp_path / "run")]) == 0
        heard = station.recv_match(blocking=True, timeout=1.0)
    finally:
        station.close()
    assert heard is None
    log = mavutil.mavlink_connection(str(tlog))
    types = {message.get_type() for message in iter(log.recv_match, None)}
    log.close()
    assert {"HEARTBEAT", "ATTITUDE", "NAMED_VALUE_FLOAT"} <= types
