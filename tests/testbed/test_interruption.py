"""A run killed or interrupted mid-way leaves a readable run folder that says so."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flightid.testbed.scenario import Scenario

pytestmark = pytest.mark.jsbsim
SRC = Path(__file__).resolve().parents[2] / "src"
#: Interrupts sent at random moments by the test below, and how many fly at once.
INTERRUPTS, AT_ONCE = 20, 4


def start_long_flight(out: Path, *, plant: str = "jsbsim") -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, "-m", "flightid.cli", "fly", "--plant", plant, "--duration", "3000",
                             "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_rows(path: Path, rows: int, timeout_s: float = 300.0) -> None:
    # (a guard against a hung flight, not a timing: four flights that compile their kernels at
    # once on a loaded 2-core machine took over a minute to their first row)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        time.sleep(0.01)
    raise AssertionError(f"{path} did not reach {rows} rows in {timeout_s} s")


def read_history(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert rows and all(None not in row and all(v != "" for v in row.values()) for row in rows)
    return rows


def assert_interrupted_cleanly(process: subprocess.Popen, out: Path, number: int) -> None:
    _, err = process.communicate(timeout=300)
    assert process.returncode == 128 + number, err
    assert "Traceback" not in err and "SystemError" not in err, err
    rows = read_history(out / "history.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["end_reason"] == "interrupted"
    # The final summary covers exactly what history.csv holds, sample by sample.
    assert summary["duration_s"] == pytest.approx(float(rows[-1]["time_s"]))
    np.testing.assert_allclose(np.diff([float(r["time_s"]) for r in rows]), 0.2, atol=1e-6)
    assert not list(out.glob("*.tmp"))


@pytest.mark.parametrize("how", ["kill", "interrupt"])
def test_interrupted_run_folder_stays_readable(tmp_path, how):
    out = tmp_path / "run"
    process = start_long_flight(out)
    try:
        wait_for_rows(out / "history.csv", 30)
        if how == "kill":
            process.send_signal(signal.SIGKILL)
            process.wait(timeout=60)
        else:
            process.send_signal(signal.SIGINT)
            assert_interrupted_cleanly(process, out, signal.SIGINT)
    finally:
        if process.poll() is None:
            process.kill()
    assert Scenario.load(out / "config.toml").flight.duration_s == 3000.0
    if how == "kill":
        read_history(out / "history.csv")
        assert json.loads((out / "summary.json").read_text()) == {"completed": False, "end_reason": "running"}


def test_every_interrupt_at_a_random_moment_ends_cleanly(tmp_path):
    # Ctrl-C (SIGINT) and SIGTERM alternately, each at a random moment of the flight (inside the
    # compiled kernels as often as not): every one ends at a sample boundary, exit 130 or 143.
    # FLIGHTID_INTERRUPT_SEED picks other moments (the closing note's 50 runs by hand).
    rng = np.random.default_rng(int(os.environ.get("FLIGHTID_INTERRUPT_SEED", "2026")))
    for first in range(0, INTERRUPTS, AT_ONCE):
        flights = []
        for i in range(first, first + AT_ONCE):
            out = tmp_path / f"run{i}"
            flights.append((start_long_flight(out), out, signal.SIGINT if i % 2 == 0 else signal.SIGTERM,
                            float(rng.uniform(0.0, 0.8))))
        try:
            for _process, out, _, _ in flights:
                wait_for_rows(out / "history.csv", 1)
            started = time.monotonic()
            for process, _, number, delay in sorted(flights, key=lambda f: f[3]):
                time.sleep(max(0.0, started + delay - time.monotonic()))
                process.send_signal(number)
            for process, out, number, _ in flights:
                assert_interrupted_cleanly(process, out, number)
        finally:
            for process, *_ in flights:
                if process.poll() is None:
                    process.kill()


def test_a_stop_asked_before_the_first_sample_leaves_a_readable_folder(tmp_path):
    # (a SIGTERM during a slow model's trim and linearisation left no sample, and the figures of an
    # empty history raised a traceback)
    from flightid.evidence.flights import fly_once
    from flightid.testbed import interruption

    out = tmp_path / "run"
    with interruption.handled():
        os.kill(os.getpid(), signal.SIGTERM)
        _, summary = fly_once(Scenario().replace(flight={"plant": "linear"}), out=out, label="ekf")
    with interruption.handled():        # (entering clears the request, for the tests after this one)
        assert not interruption.requested()
    assert summary["completed"] is False and summary["end_reason"] == "interrupted"
    assert json.loads((out / "summary.json").read_text())["end_reason"] == "interrupted"
    assert (out / "history.csv").is_file() and not list(out.glob("*.png"))
