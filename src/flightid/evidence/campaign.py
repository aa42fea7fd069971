"""Campaigns: closed-loop runs over seeds x a grid of conditions x estimators, at scale.

Each task is one closed-loop run (:func:`flightid.testbed.loop.run_scenario`) of the base
scenario with one seed, one grid point and one estimator. On the linear plant the tasks of one
grid point and estimator are flown in batches stepped together
(:func:`flightid.testbed.batched_loop.run_batch`, each run the single loop's for its seed).
Tasks and batches run in a local process pool or on a Dask cluster; each finished task is
appended to ``results.csv`` (flushed) as it completes, so an interrupted campaign loses nothing
and ``resume`` runs only the tasks that are missing. The table is the same whichever way it ran:
every task is seeded by its own seed.

Every row says which scenario it ran: plant, flight condition, noise scale, excitation, estimator
and its options, seed, and a fingerprint of the whole scenario. Resuming into a folder whose
``config.toml`` differs from the campaign asked for is refused, naming the difference, before
anything is written.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightid.errors import InputError
from flightid.evidence.evaluation import evaluation_of
from flightid.evidence.parallel import completed
from flightid.evidence.predictions import predict
from flightid.identification.registry import expanded_variant
from flightid.testbed.batched_loop import run_batch, why_not_batched
from flightid.testbed.parts import truth_for
from flightid.testbed.scenario import Scenario

#: Grid keys, the scenario key each sets and the type of its values.
GRID_KEYS = {"mach": ("flight", "mach", float), "altitude_m": ("flight", "altitude_m", float),
             "noise_scale": ("noise", "scale", float), "plant": ("flight", "plant", str),
             "excitation": ("excitation", "kind", str)}
#: What identifies a row's scenario, first in every row.
IDENTITY_COLUMNS = ["task", "seed", "estimator", "estimator_options", "plant", "mach", "altitude_m", "noise_scale",
                    "excitation", "fingerprint"]


def parse_grid(text: str | None) -> dict[str, list]:
    """``"mach=0.6,0.9 plant=linear,jsbsim"`` -> {"mach": [0.6, 0.9], "plant": ["linear", "jsbsim"]}."""
    grid = {}
    for item in (text or "").split():
        key, _, values = item.partition("=")
        if key not in GRID_KEYS:
            raise InputError(f"--grid: unknown key {key!r}; expected some of: {', '.join(GRID_KEYS)}")
        kind = GRID_KEYS[key][2]
        try:
            grid[key] = [kind(v) for v in values.split(",")]
        except ValueError:
            raise InputError(f"--grid: {item!r}: expected {key}=number,number,...") from None
    return grid


def _label(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Task:
    """One run of the campaign: a seed, an estimator and a grid point."""

    task: str
    seed: int
    estimator: str
    point: tuple[tuple[str, float | str], ...]

    def scenario(self, base: Scenario) -> Scenario:
        """The base scenario with this task's seed, estimator and grid point. A variant with fixed options
        is written as its built-in method and options (:func:`expanded_variant`), as the rows and
        fingerprints of earlier campaigns hold it; any other name as itself."""
        method, options = expanded_variant(self.estimator)
        sections: dict[str, dict] = {"flight": {"seed": self.seed},
                                     "estimator": {"method": method, "options": dict(options)}}
        for key, value in self.point:
            section, field, _ = GRID_KEYS[key]
            sections.setdefault(section, {})[field] = value
        return base.replace(**sections)


def campaign_tasks(*, runs: int, grid: dict[str, list], estimators: list[str], first_seed: int = 0) -> list[Task]:
    """Seeds x grid points x estimators, each with a stable identifier (its row key in results.csv)."""
    keys = list(grid)
    tasks = []
    for values in itertools.product(*(grid[k] for k in keys)):
        point = tuple(zip(keys, values, strict=True))
        for estimator in estimators:
            for seed in range(first_seed, first_seed + runs):
                label = "-".join([f"s{seed}", estimator] + [f"{k}{_label(v)}" for k, v in point])
                tasks.append(Task(task=label, seed=seed, estimator=estimator, point=point))
    return tasks


def fingerprint(scenario: Scenario) -> str:
    """A short hash of everything a scenario says (its TOML)."""
    return hashlib.sha256(scenario.to_toml().encode()).hexdigest()[:12]


def identity(task: Task, scenario: Scenario) -> dict:
    """The identity columns of a task's row."""
    return {"task": task.task, "seed": task.seed, "estimator": task.estimator,
            "estimator_options": json.dumps(scenario.estimator.options, sort_keys=True),
            "plant": scenario.flight.plant, "mach": scenario.flight.condition.mach,
            "altitude_m": scenario.flight.condition.altitude_m,
            "noise_scale": scenario.noise.scale, "excitation": scenario.excitation.kind,
            "fingerprint": fingerprint(scenario)}


#: Runs of a batch stepped together (:func:`task_batches`): enough that a sample's Python cost is
#: shared by many, few enough that a campaign's progress and Ctrl-C come often.
BATCH_RUNS = 100
#: The history a batch may hold (bytes); longer flights go in smaller batches.
BATCH_HISTORY_BYTES = 2**28


def task_batches(base: Scenario, tasks: list[Task]) -> list[list[Task]]:
    """The tasks in the groups they are flown in: up to :data:`BATCH_RUNS` seeds of one grid
    point and estimator where :func:`~flightid.testbed.batched_loop.why_not_batched` allows, else
    one task each."""
    groups: dict[tuple, list[Task]] = {}
    for task in tasks:
        groups.setdefault((task.estimator, task.point), []).append(task)
    batches = []
    for group in groups.values():
        scenario = group[0].scenario(base)
        if len(group) == 1 or why_not_batched(scenario) is not None:
            batches += [[task] for task in group]
            continue
        row_bytes = 8 * (scenario.n_samples + 1) * 64
        size = max(1, min(BATCH_RUNS, BATCH_HISTORY_BYTES // row_bytes))
        batches += [group[i:i + size] for i in range(0, len(group), size)]
    return batches


def run_tasks(tasks: list[Task], base: Scenario, ceilings: bool = False) -> list[dict]:
    """Fly the tasks (one grid point and estimator, stepped together where they can be); their
    rows of the results table, as text (``ceilings``: with the training flight's best output-error
    model's validation fit, a least-squares fit per run)."""
    scenarios = [task.scenario(base) for task in tasks]
    results = run_batch(scenarios, truth=truth_for(scenarios[0]))
    rows = (task_row(task, scenario, result, ceilings=ceilings)
            for task, scenario, result in zip(tasks, scenarios, results, strict=True))
    # As text, as results.csv holds them: formatted once, here in the worker, not again by the
    # process that writes the file (a row has some four hundred figures).
    return [{key: "" if value is None else str(value) for key, value in row.items()} for row in rows]


def task_row(task: Task, scenario: Scenario, result, *, ceilings: bool = False) -> dict:
    """The results-table row of a flown task."""
    summary = result.summary()
    row = {**identity(task, scenario),
           "completed": int(summary["completed"]), "end_reason": summary["end_reason"],
           "tracking_ratio": summary["tracking"]["relative_rms_error_after_15s"],
           "saturation_fraction": summary["saturation_fraction"], "wall_time_s": summary["wall_time_s"]}
    final = result.final_parameters
    for name, value, true in zip(result.parameter_names, final, result.true_parameters, strict=True):
        row[f"final_{name}"] = float(value)
        row[f"relative_error_{name}"] = float((value - true) / abs(true))   # signed, against the trim model
    row.update(evaluation_of(result).row())
    if result.identified_any:
        row.update(predict(result, ceilings=ceilings).row())
    return row


#: The summary's columns that hold text; every other one holds a number.
TEXT_COLUMNS = frozenset({"estimator", "sensitive_parameters", *(key for key, (_, _, kind) in GRID_KEYS.items()
                                                                 if kind is str)})
#: Rows read at a time by :meth:`ResultsTable.columns_with`.
CHUNK_ROWS = 1000


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:                                   # "" or "None": nothing measured
        return math.nan


class ResultsTable:
    """``results.csv`` in the campaign folder: one row per finished task, appended and flushed.

    The table keeps the finished tasks' names, not their rows (some four hundred figures each,
    about 35 KiB as Python text): :attr:`rows` and :meth:`rows_with` read them back from the file,
    the latter only the columns asked for, and :meth:`columns_with` those columns as arrays (what
    the summary reads: 8 bytes a figure, whatever the campaign's size).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.done: set[str] = set()
        self._fields: list[str] = []
        if self.path.exists():
            with open(self.path, newline="") as handle:
                reader = csv.DictReader(handle)
                self.done = {row["task"] for row in reader}
                self._fields = list(reader.fieldnames or [])
        self._file = None
        self._writer = None

    @property
    def finished(self) -> int:
        """How many tasks the table holds."""
        return len(self.done)

    @property
    def rows(self) -> list[dict]:
        """Every row, every column, as text (read from the file)."""
        return self.rows_with(lambda column: True)

    def rows_with(self, wanted: Callable[[str], bool]) -> list[dict]:
        """Every row with only the columns ``wanted`` says yes to, as text (streamed from the file)."""
        if not self.path.exists():
            return []
        if self._file is not None:
            self._file.flush()
        with open(self.path, newline="") as handle:
            reader = csv.DictReader(handle)
            kept = [column for column in reader.fieldnames or [] if wanted(column)]
            return [{column: row[column] for column in kept} for row in reader]

    def columns_with(self, wanted: Callable[[str], bool]) -> dict[str, np.ndarray]:
        """The columns ``wanted`` says yes to, every row, as arrays: text (:data:`TEXT_COLUMNS`) as
        shared str objects, the rest as floats (NaN where empty). Read :data:`CHUNK_ROWS` rows at a
        time, so that a figure costs its 8 bytes however many runs the campaign holds."""
        if not self.path.exists():
            return {}
        if self._file is not None:
            self._file.flush()
        with open(self.path, newline="") as handle:
            reader = csv.reader(handle)
            kept = [(index, column) for index, column in enumerate(next(reader, [])) if wanted(column)]
            parts: dict[str, list[np.ndarray]] = {column: [] for _, column in kept}
            while chunk := list(itertools.islice(reader, CHUNK_ROWS)):     # (each row holds every column)
                for index, column in kept:
                    values = [row[index] if index < len(row) else "" for row in chunk]
                    parts[column].append(np.array([sys.intern(v) for v in values], dtype=object)
                                         if column in TEXT_COLUMNS else np.array([_number(v) for v in values]))
        return {column: np.concatenate(chunks) if chunks else np.empty(0, object if column in TEXT_COLUMNS else float)
                for column, chunks in parts.items()}

    def append(self, row: dict) -> None:
        if self._writer is None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self._file = open(self.path, "a", newline="")  # noqa: SIM115 - appended row by row, closed by close()
            self._fields = list(row) if new or not self._fields else self._fields
            # A folder begun by an earlier version keeps its columns (figures added since are left out).
            self._writer = csv.DictWriter(self._file, fieldnames=self._fields,
                                          extrasaction="raise" if new else "ignore")
            if new:
                self._writer.writeheader()
        self._writer.writerow(row)
        self._file.flush()
        self.done.add(row["task"])

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file = self._writer = None


def scenario_differences(old: Scenario, new: Scenario) -> list[str]:
    """``table.key = old -> new`` for every key two scenarios disagree on."""
    before, after = old.to_dict(), new.to_dict()
    return [f"{table}.{key} = {before[table].get(key)!r} -> {after[table].get(key)!r}"
            for table in after for key in sorted(set(before.get(table, {})) | set(after[table]))
            if before.get(table, {}).get(key) != after[table].get(key)]


def check_resume(out: Path, base: Scenario, tasks: list[Task]) -> None:
    """Refuse to resume ``out`` when its campaign is not ``base`` (one line naming what differs)."""
    config = out / "config.toml"
    if not config.exists():
        raise InputError(f"--resume: {out} has no config.toml; expected the folder of an earlier campaign")
    differences = scenario_differences(Scenario.load(config), base)
    if differences:
        raise InputError(f"--resume: {out} holds a different campaign: {'; '.join(differences)}")
    expected = {task.task: fingerprint(task.scenario(base)) for task in tasks}
    for row in ResultsTable(out / "results.csv").rows_with(lambda column: column in ("task", "fingerprint")):
        if row["task"] in expected and row.get("fingerprint") != expected[row["task"]]:
            raise InputError(f"--resume: {out}/results.csv row {row['task']} ran another scenario "
                             f"(fingerprint {row.get('fingerprint')!r}, expected {expected[row['task']]!r})")


def run_campaign(base: Scenario, tasks: list[Task], *, out: Path, workers: int = 2, dask: str | None = None,
                 resume: bool = False, progress=None, ceilings: bool = False) -> ResultsTable:
    """Run the tasks not yet in ``out/results.csv`` and append each as it finishes.

    Stops handing out tasks at a Ctrl-C or SIGTERM (:mod:`flightid.testbed.interruption`); the
    rows of the finished ones are all in ``results.csv``.
    """
    out = Path(out)
    results_path = out / "results.csv"
    if results_path.exists() and not resume:
        raise InputError(f"{results_path} exists: pass --resume to continue that campaign, or choose another --out")
    if resume and results_path.exists():
        check_resume(out, base, tasks)
    out.mkdir(parents=True, exist_ok=True)
    base.save(out / "config.toml")
    table = ResultsTable(results_path)
    todo = [t for t in tasks if t.task not in table.done]
    if progress:
        progress(len(tasks) - len(todo), len(tasks))
    try:
        for rows in completed(run_tasks, task_batches(base, todo), workers=workers, dask=dask, base=base,
                              ceilings=ceilings):
            for row in rows:
                table.append(row)
            if progress:
                progress(table.finished, len(tasks))
    finally:
        table.close()
    return table


def column_values(rows: list[dict], key: str) -> np.ndarray:
    """The figures ``key`` of result rows as floats, NaN where a row has none."""
    return np.array([float(row[key]) if row.get(key) not in (None, "", "None") else np.nan for row in rows])


def finite_median(values: np.ndarray) -> float:
    """The median of ``values`` without their NaNs; NaN when none is finite (nothing measured)."""
    return float(np.nanmedian(values)) if np.isfinite(values).any() else math.nan


def finite_mean(values: np.ndarray) -> float:
    """The mean of ``values`` without their NaNs; NaN when none is finite."""
    return float(np.nanmean(values)) if np.isfinite(values).any() else math.nan


#: The figures :func:`summarize` and the campaign's plot read of each row.
SUMMARY_FIGURES = ("estimator", "completed", "tracking_ratio", "worst_sensitive_error", "worst_sensitive_bound",
                   "median_scaled_error", "sensitive_within_10pct", "sensitive_parameters")


def summary_column(column: str) -> bool:
    """Whether :func:`summarize` or :func:`~flightid.evidence.plots.plot_campaign` reads ``column``."""
    return column in SUMMARY_FIGURES or column in GRID_KEYS or column.startswith(("worst_sensitive_error_at_",
                                                                                     "worst_sensitive_bound_at_"))


def sensitive_names(texts: Iterable[str | None]) -> list[str]:
    """The sensitive parameters that the rows' ``sensitive_parameters`` texts name (one case's:
    every row names the same; none in the rows of a folder begun before the column was kept)."""
    return next((text.split() for text in texts if text), [])


def summarize(columns: dict[str, np.ndarray], *, grid_keys: list[str]) -> tuple[str, list[dict]]:
    """Per grid point and estimator of the results' ``columns``
    (``ResultsTable.columns_with(summary_column)``): runs, completed, the median tracking ratio and
    the medians of the identification figures at the end (evaluation.py): the worst sensitive
    relative error against the reachable model beside its bound, how many parameters are sensitive
    (those the case's flights determine: it depends on the aircraft, its condition and the
    identified rows), the fraction of runs with all of them within 10 %, the median scale-aware
    error. Cells sorted, so the table does not depend on completion order."""
    estimators = columns.get("estimator")
    if estimators is None or not len(estimators):
        return "no finished runs\n", []
    keys = [np.unique(columns[key], return_inverse=True) for key in [*grid_keys, "estimator"]]
    uniques, codes = [values for values, _ in keys], [code for _, code in keys]
    shape = [len(values) for values in uniques]
    cell = np.ravel_multi_index(codes, shape)           # in the order of the sorted keys

    def figure(column: str, members: np.ndarray) -> np.ndarray:
        values = columns.get(column)
        return np.full(int(members.sum()), math.nan) if values is None else values[members]

    header = [*grid_keys, "estimator", "runs", "completed", "tracking ratio", "worst sensitive error vs reachable",
              "its bound", "sensitive", "all sensitive within 10 %", "scale-aware error"]
    lines = ["Medians over the runs of each cell, at the end of the runs; errors against the reachable model "
             "(evaluation.py).", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    records = []
    for index in np.unique(cell):
        members = cell == index
        key = [values[code] for values, code in zip(uniques, np.unravel_index(index, shape), strict=True)]
        runs = int(members.sum())
        record = {**dict(zip(grid_keys, key[:-1], strict=True)), "estimator": key[-1], "runs": runs,
                  "completed": int(np.nansum(figure("completed", members)))}
        for name, column in (("tracking_ratio_median", "tracking_ratio"),
                             ("worst_sensitive_error_median", "worst_sensitive_error"),
                             ("worst_sensitive_bound_median", "worst_sensitive_bound"),
                             ("median_scaled_error_median", "median_scaled_error")):
            record[name] = finite_median(figure(column, members))
        record["sensitive_within_10pct_fraction"] = finite_mean(figure("sensitive_within_10pct", members))
        named = columns.get("sensitive_parameters")
        record["sensitive_parameters"] = sensitive_names(() if named is None else named[members])
        records.append(record)
        lines.append("| " + " | ".join([_label(v) for v in key[:-1]] + [
            key[-1], str(runs), str(record["completed"]), f"{record['tracking_ratio_median']:.3f}",
            f"{100 * record['worst_sensitive_error_median']:.1f} %",
            f"{100 * record['worst_sensitive_bound_median']:.1f} %",
            str(len(record["sensitive_parameters"]) or ""),
            f"{100 * record['sensitive_within_10pct_fraction']:.0f} %",
            f"{record['median_scaled_error_median']:.3f}"]) + " |")
    return "\n".join(lines) + "\n", records
