"""``flightid fly --mavlink``: a real pymavlink receiver on loopback decodes the flight."""

import json
import socket
import threading
import time

import numpy as np
import pytest
from udp_ports import free_udp_port

from flightid.cli import main

pytest.importorskip("pymavlink")

pytestmark = [pytest.mark.network, pytest.mark.jsbsim]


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
    # A deep socket buffer (the kernel caps it at net.core.rmem_max) so a receiver thread that a
    # loaded machine deschedules for a moment loses nothing; UDP may still drop, see below.
    receiver.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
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
    # UDP is lossy: the rate is checked on the lossless .tlog below; here, that a real socket
    # carried most of the flight (two fresh-clone runs on a loaded machine heard 72 and 97 of 100).
    assert len(attitude) >= 4 * 25 // 2
    positions = [m for m in received if m.get_type() == "GLOBAL_POSITION_INT"]
    assert all(abs(m.alt / 1000.0 - 3000.0) < 20.0 for m in positions)
    names = {m.name for m in received if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert {"a11", "a13", "b11", "b32", "track_err"} <= names

    # ATTITUDE roll at a sample time matches the history's true bank (trim bank added back).
    history = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    summary = json.loads((out / "summary.json").read_text())
    by_ms = {m.time_boot_ms: m.roll for m in attitude}
    matched = 0
    for t, phi in zip(history["time_s"], history["true_phi"], strict=True):
        ms = int(round(t * 1000))
        if ms in by_ms:
            matched += 1
            assert by_ms[ms] == pytest.approx(phi, abs=np.radians(0.5))
    assert matched >= 10
    assert summary["telemetry"]["send_errors"] == 0

    # The .tlog holds every message sent, at its rate; what the receiver heard is those messages,
    # byte for byte, in the same order, with none invented (a subsequence of the log).
    log = mavutil.mavlink_connection(str(tlog))
    logged = [(m.get_type(), m.get_msgbuf()) for m in iter(log.recv_match, None) if m.get_type() != "BAD_DATA"]
    log.close()
    assert 4 * 25 - 2 <= [kind for kind, _ in logged].count("ATTITUDE") <= 4 * 25 + 3
    assert logged[-1][0] == "STATUSTEXT"  # the end-of-run event
    remaining = iter(logged)
    assert all(any((m.get_type(), m.get_msgbuf()) == entry for entry in remaining) for m in received)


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


def test_a_longitudinal_flight_streams_its_pitch_and_names_its_axis(tmp_path, monkeypatch):
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    tlog, out = tmp_path / "flight.tlog", tmp_path / "run"
    assert main(["fly", "--aircraft", "737", "--axis", "longitudinal", "--duration", "8", "--tlog", str(tlog),
                 "--out", str(out)]) == 0
    log = mavutil.mavlink_connection(str(tlog))
    messages = [m for m in iter(log.recv_match, None) if m.get_type() != "BAD_DATA"]
    log.close()
    first_text = next(m.text for m in messages if m.get_type() == "STATUSTEXT")
    assert "737" in first_text and "longitudinal" in first_text
    assert {"a22", "a33", "b31", "track_err"} <= {m.name for m in messages if m.get_type() == "NAMED_VALUE_FLOAT"}
    # ATTITUDE pitch at a sample time is the history's true pitch with the trim pitch added back.
    history = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    by_ms = {m.time_boot_ms: m.pitch for m in messages if m.get_type() == "ATTITUDE"}
    pitches = [(by_ms[int(round(t * 1000))], theta) for t, theta in zip(history["time_s"], history["true_theta"],
                                                                        strict=True) if int(round(t * 1000)) in by_ms]
    assert len(pitches) >= 30
    offsets = np.array([pitch - theta for pitch, theta in pitches])
    assert np.ptp(offsets) < np.radians(0.05)                  # one constant: the trim pitch
    assert np.ptp([theta for _, theta in pitches]) > np.radians(0.5)   # and the pitch moved


def test_the_linear_plant_flies_a_longitudinal_track_for_the_ground_station(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    tlog, out = tmp_path / "flight.tlog", tmp_path / "run"
    assert main(["fly", "--aircraft", "c172p", "--axis", "longitudinal", "--plant", "linear", "--duration", "6",
                 "--tlog", str(tlog), "--out", str(out)]) == 0
    assert "pitch_rate.png" in capsys.readouterr().out and (out / "pitch_rate.png").is_file()
    log = mavutil.mavlink_connection(str(tlog))
    messages = [m for m in iter(log.recv_match, None) if m.get_type() in ("ATTITUDE", "VFR_HUD")]
    log.close()
    huds = [m for m in messages if m.get_type() == "VFR_HUD"]
    # The track climbs and sinks with the pitch, and its airspeed moves with V: not held at trim.
    assert max(m.climb for m in huds) > 0.5 and min(m.climb for m in huds) < -0.5
    assert np.ptp([m.alt for m in huds]) > 1.0 and np.ptp([m.airspeed for m in huds]) > 0.1
    assert np.ptp([m.pitch for m in messages if m.get_type() == "ATTITUDE"]) > np.radians(1.0)
