"""Run folders: what a run leaves on disk, readable even after an interruption.

``config.toml`` (the exact scenario, re-runnable with ``--config``) is written before the run;
``history.csv`` is streamed and flushed as samples are produced; ``summary.json`` is written
atomically at start (``"completed": false``) and again at the end, so a killed run leaves a
readable folder whose summary says it did not complete.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from flightid.files import write_text_atomic
from flightid.testbed.scenario import Scenario


def write_json_atomic(path: Path, data: dict) -> Path:
    return write_text_atomic(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


class RunRecorder:
    """An observer of the closed loop that streams ``history.csv`` (``columns``) into ``folder``."""

    #: Rows between flushes: one simulated second at T = 0.2 s.
    FLUSH_EVERY = 5

    def __init__(self, folder: Path, scenario: Scenario, *, columns: list[str]) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        scenario.save(self.folder / "config.toml")
        write_json_atomic(self.folder / "summary.json", {"completed": False, "end_reason": "running"})
        self._file = open(self.folder / "history.csv", "w", newline="")  # noqa: SIM115 - closed by finish()
        self._writer = csv.writer(self._file)
        self._writer.writerow(columns)
        self._rows_written = 0

    def _write(self, row) -> None:
        # 17 significant digits: every double read back as itself, so a run replays exactly from its file.
        self._writer.writerow([f"{v:.17g}" for v in row])
        self._rows_written += 1

    def on_sample(self, record) -> None:
        self._write(record.row)
        if record.k % self.FLUSH_EVERY == 0:
            self._file.flush()

    def on_event(self, event) -> None:
        pass

    def finish(self, result, *, summary: dict | None = None) -> dict:
        """Complete and close the history, then write the final ``summary.json``: ``summary``, or
        the run's own :meth:`~flightid.testbed.records.RunResult.summary`. A Ctrl-C can land
        between a sample's record and its row: the rows the result holds beyond those written are
        written here, so the two files always agree."""
        for row in result.history[self._rows_written:]:
            self._write(row)
        self._file.close()
        summary = result.summary() if summary is None else summary
        write_json_atomic(self.folder / "summary.json", summary)
        return summary
