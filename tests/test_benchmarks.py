"""The scripts in benchmarks/ run against the package as it is (they are not imported elsewhere)."""

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_the_identifier_variants_benchmark_runs_and_tabulates():
    run = subprocess.run([sys.executable, str(BENCHMARKS / "identifier_variants.py"), "--seeds", "1", "--duration",
                          "20", "--plant", "linear", "--only", "ekf,ekf_fixed,mv", "--workers", "1"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    rows = [line for line in run.stdout.splitlines() if line.startswith("| EKF") or line.startswith("| MV")]
    assert len(rows) == 3 and all(" | 1 | " in row for row in rows)          # one seed each, completed
