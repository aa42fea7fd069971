"""A run killed or interrupted mid-way leaves a readable run folder that says so."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flightid.testbed.scenario import Scenario

pytestmark = pytest.mark.jsbsim


def start_long_flight(out: Path) -> subprocess.Popen:
    src = Path(__file__).resolve().parents[2] / "src"
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, "-m", "flightid.cli", "fly", "--duration", "3000", "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_rows(path: Path, rows: int, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {rows} rows in {timeout_s} s")


def read_history(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert rows and all(None not in row and all(v != "" for v in row.values()) for row in rows)
    return rows


@pytest.mark.parametrize("how", ["kill", "interrupt"])
def test_interrupted_run_folder_stays_readable(tmp_path, how):
    out = tmp_path / "run"
    process = start_long_flight(out)
    try:
        wait_for_rows(out / "history.csv", 30)
        process.send_signal(signal.SIGKILL if how == "kill" else signal.SIGINT)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert Scenario.load(out / "config.toml").flight.duration_s == 3000.0
    rows = read_history(out / "history.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    if how == "interrupt":
        assert process.returncode == 130
        assert "interrupted" in summary["end_reason"]
        # The final summary covers exactly what history.csv holds.
        assert summary["duration_s"] == pytest.approx(float(rows[-1]["time_s"]))
    else:
        assert summary["end_reason"] == "running"
    assert not list(out.glob("*.tmp"))
