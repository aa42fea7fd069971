"""The closed-loop identification study (``flightid study --closed-loop``), docs/method.md section 11.

Seeds x plant {linear, jsbsim} x excitation {none, multisine} x estimator, each a closed-loop run
of the default scenario at one flight condition, flown as a campaign (resumable, in a process
pool) and reported against the reachable model and the equation-error bound
(:mod:`flightid.evidence.evaluation`): per parameter, the fraction of seeds within 10 % of the
reachable model at each checkpoint; the median worst sensitive error beside the median worst
bound; the median scale-aware error; the error over the bound; tracking; what the excitation
costs (surface and sideslip RMS over the same estimator without it); and what each surface moves
on its own (the share of its variance the true state does not explain, the part commanded and the
part that is measurement noise fed back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightid.errors import InputError
from flightid.evidence.campaign import (
    ResultsTable,
    campaign_tasks,
    column_values,
    finite_mean,
    finite_median,
    run_campaign,
    sensitive_names,
)
from flightid.evidence.evaluation import CHECKPOINTS_S, OWN_MOTION_PARTS, WITHIN, own_motion_keys
from flightid.evidence.variants import CLOSED_LOOP_ESTIMATORS
from flightid.identification.registry import resolve_method
from flightid.testbed.scenario import EXCITATION_KINDS, PLANTS, Scenario

#: The target for MV: its median worst sensitive error within this factor of the median bound.
BOUND_FACTOR = 1.5


@dataclass(frozen=True)
class ClosedLoopStudyConfig:
    """What one closed-loop study flies (the base scenario gives everything else)."""

    runs: int = 100
    duration_s: float = 300.0
    plants: tuple[str, ...] = PLANTS
    excitations: tuple[str, ...] = ("none", "multisine")
    estimators: tuple[str, ...] = CLOSED_LOOP_ESTIMATORS
    first_seed: int = 0
    workers: int = 2
    dask: str | None = None
    ceilings: bool = False

    def check(self) -> None:
        if self.runs < 1:
            raise InputError(f"study --closed-loop: runs = {self.runs}; expected at least 1")
        if not self.duration_s >= CHECKPOINTS_S[0]:
            raise InputError(f"study --closed-loop: duration {self.duration_s:g} s; expected at least "
                             f"{CHECKPOINTS_S[0]:g} s (the first checkpoint the report scores)")
        for name, values, allowed in (("plant", self.plants, PLANTS),
                                      ("excitation", self.excitations, EXCITATION_KINDS)):
            unknown = [v for v in values if v not in allowed]
            if unknown or not values:
                raise InputError(f"study --closed-loop: {name} {unknown or values}; expected some of: "
                                 f"{', '.join(allowed)}")
        if not self.estimators:
            raise InputError("study --closed-loop: estimator (); expected one or more methods")
        for estimator in self.estimators:
            try:
                resolve_method(estimator)
            except InputError as error:
                raise InputError(f"study --closed-loop: estimator {estimator}: {error}") from None


def run_closed_loop_study(base: Scenario, config: ClosedLoopStudyConfig, *, out: Path, resume: bool = False,
                          progress=None) -> ResultsTable:
    """Fly the study as a campaign into ``out`` (``results.csv``, one row per run)."""
    config.check()
    base = base.replace(flight={"duration_s": config.duration_s, "seed": config.first_seed})
    grid = {"plant": list(config.plants), "excitation": list(config.excitations)}
    tasks = campaign_tasks(runs=config.runs, grid=grid, estimators=list(config.estimators),
                           first_seed=config.first_seed)
    return run_campaign(base, tasks, out=out, workers=config.workers, dask=config.dask, resume=resume,
                        progress=progress, ceilings=config.ceilings)


def _median(rows: list[dict], key: str) -> float:
    return finite_median(column_values(rows, key))


def _scored(rows: list[dict], key: str, *, failed: float) -> np.ndarray:
    """An accuracy figure of each run, with ``failed`` for a run that did not complete (it left
    the envelope, or its estimator failed) where completed runs have the figure: a departure
    counts against its estimator instead of leaving the cell."""
    values = column_values(rows, key)
    if np.isfinite(values).any():
        values[column_values(rows, "completed") != 1] = failed
    return values


def _scored_median(rows: list[dict], key: str) -> float:
    return _median_counting_failures(_scored(rows, key, failed=math.inf))


def _median_counting_failures(values: np.ndarray) -> float:
    """The median where a failed run's infinity counts: a cell whose every run failed is
    "failed", not "-" (NaN only where no run has the figure)."""
    return float(np.nanmedian(values)) if not np.isnan(values).all() else math.nan


def _percent(value: float) -> str:
    """A fraction as a percentage; an infinite median error means most runs did not complete."""
    return "-" if math.isnan(value) else "failed" if math.isinf(value) else f"{100 * value:.0f} %"


def _signed_percent(low: float, median: float, high: float) -> str:
    def signed(value: float) -> str:
        return f"{round(100 * value):+d}"          # an integer, so that -0.3 % reads +0, not -0

    return "-" if math.isnan(median) else f"{signed(median)} ({signed(low)}..{signed(high)})"


def cells(rows: list[dict]) -> dict[tuple[str, str, str], list[dict]]:
    """The rows by (plant, excitation, estimator)."""
    grouped: dict[tuple[str, str, str], list[dict]] = {}
    for row in rows:
        grouped.setdefault((row["plant"], row["excitation"], row["estimator"]), []).append(row)
    return dict(sorted(grouped.items()))


def reported_checkpoints(*cell_figures: dict) -> list[float]:
    """The checkpoints at which any of these cells has a worst error (a failure's counts; a run too
    short for it has none)."""
    return [t for t in CHECKPOINTS_S if any(not math.isnan(f[f"worst_error_at_{t:g}s"]) for f in cell_figures)]


def _surfaces(rows: list[dict]) -> list[str]:
    """The surfaces the rows' flights had (aileron, rudder; elevator), from their own-motion keys."""
    suffix = f"_{OWN_MOTION_PARTS[0]}_share"
    return [key.removesuffix(suffix) for key in rows[0] if key.endswith(suffix)]


def _cost_keys(rows: list[dict]) -> list[str]:
    """The RMS columns of the rows: each surface's, then the range state's (sideslip; alpha)."""
    surfaces = [f"{surface}_rms_deg" for surface in _surfaces(rows)]
    return surfaces + [key for key in rows[0] if key.endswith("_rms_deg") and key not in surfaces]


def cell_figures(rows: list[dict]) -> dict:
    """The medians and fractions of one cell (module docstring)."""
    sensitive = sensitive_names(row.get("sensitive_parameters") for row in rows)
    figures = {"runs": len(rows), "completed": int(np.nansum(column_values(rows, "completed"))),
               "tracking_ratio": _median(rows, "tracking_ratio"),
               "median_scaled_error": _scored_median(rows, "median_scaled_error"),
               **{key: _median(rows, key) for key in _cost_keys(rows)},
               **{key: _median(rows, key) for key in own_motion_keys(_surfaces(rows))}}
    for t in CHECKPOINTS_S:
        at = f"at_{t:g}s"
        figures[f"worst_error_{at}"] = _scored_median(rows, f"worst_sensitive_error_{at}")
        figures[f"worst_bound_{at}"] = _median(rows, f"worst_sensitive_bound_{at}")
        figures[f"all_within_{at}"] = finite_mean(_scored(rows, f"sensitive_within_10pct_{at}", failed=0.0))
    names = [c[len("reachable_"):] for c in rows[0] if c.startswith("reachable_")]
    over = np.array([_scored(rows, f"error_over_bound_{n}", failed=math.inf) for n in names
                     if n in sensitive])
    figures["median_error_over_bound"] = _median_counting_failures(over)
    figures["within"] = {name: {t: _fraction_within(rows, name, t) for t in CHECKPOINTS_S} for name in names}
    figures["signed_error"] = {name: _signed_error_quartiles(rows, name) for name in sensitive}
    return figures


def _signed_error_quartiles(rows: list[dict], name: str) -> list[float]:
    """Quartiles of final / reachable - 1 over the completed runs: a median far from zero with a
    narrow middle half is a bias, a median near zero with a wide one is scatter."""
    completed = column_values(rows, "completed") == 1
    errors = (column_values(rows, f"final_{name}") / column_values(rows, f"reachable_{name}") - 1.0)[completed]
    errors = errors[np.isfinite(errors)]
    return np.percentile(errors, [25, 50, 75]).tolist() if errors.size else [math.nan] * 3


def _fraction_within(rows: list[dict], name: str, t: float) -> float:
    errors = _scored(rows, f"relative_error_vs_reachable_{name}_at_{t:g}s", failed=math.inf)
    known = errors[~np.isnan(errors)]
    return float(np.mean(known < WITHIN)) if known.size else math.nan


def closed_loop_report(table: ResultsTable, *, title: str, initial_fraction: float) -> tuple[str, dict]:
    """The markdown report and its figures, by cell (``initial_fraction``: where the estimates started)."""
    every_row = table.rows                          # read from results.csv once
    rows_by_cell = cells(every_row)
    sensitive = sensitive_names(row.get("sensitive_parameters") for row in every_row)
    by_cell = {cell: cell_figures(rows) for cell, rows in rows_by_cell.items()}
    checkpoints = reported_checkpoints(*by_cell.values())
    last = checkpoints[-1]
    parameters = sum(1 for key in every_row[0] if key.startswith("reachable_"))
    lines = [f"# {title}", "",
             "Medians over the seeds of each cell. Errors are relative to the reachable model (the noise-free "
             "least-squares fit of the flown trajectory, flightid/evidence/evaluation.py); the bound is the "
             "equation-error Cramér–Rao bound of the identifier's pairs with the known noise levels. "
             "\"worst\": the largest of the sensitive parameters, those the aircraft's flights determine "
             f"({', '.join(sensitive)}). Scale-aware error: a parameter's error times its regressor's "
             f"RMS over the RMS of its row's state change, the median over the {parameters} parameters. A run "
             "that did not complete (it left the envelope, or its estimator failed) counts as a failure: infinite "
             f"errors, not within 10 %. Every unknown starts at {100 * initial_fraction:g} % of its trim value.", "",
             "## Accuracy against the bound, and tracking", "",
             "| plant | excitation | estimator | runs (completed) | " + " | ".join(f"worst error / bound at {t:g} s"
                                                                  for t in checkpoints)
             + f" | {len(sensitive)} within 10 % at the end | scale-aware error | error / bound | tracking |",
             "|---|---|---|---:|" + "---:|" * len(checkpoints) + "---:|---:|---:|---:|"]
    for (plant, excitation, estimator), f in by_cell.items():
        pairs = [f"{_percent(f[f'worst_error_at_{t:g}s'])} / {_percent(f[f'worst_bound_at_{t:g}s'])}"
                 for t in checkpoints]
        lines.append(f"| {plant} | {excitation} | {estimator} | {f['runs']} ({f['completed']}) | " + " | ".join(pairs)
                     + f" | {_percent(f[f'all_within_at_{last:g}s'])} | {f['median_scaled_error']:.3f} | "
                       f"{f['median_error_over_bound']:.2f} | {f['tracking_ratio']:.3f} |")
    lines += ["", "## Bias or scatter: the signed error against the reachable model at the end", "",
              "Median of final / reachable - 1 over the completed runs, and the middle half of them (25th to 75th "
              "percentile), %: a median far from zero with a narrow middle half is a bias, a wide middle half "
              f"around zero is scatter. After the slash, the median relative bound at {last:g} s, %.", "",
              "| plant | excitation | estimator | " + " | ".join(sensitive) + " |",
              "|---|---|---|" + "---:|" * len(sensitive)]
    for (plant, excitation, estimator), f in by_cell.items():
        rows = rows_by_cell[(plant, excitation, estimator)]
        lines.append(f"| {plant} | {excitation} | {estimator} | " + " | ".join(
            f"{_signed_percent(*f['signed_error'][name])} / "
            f"{_percent(_median(rows, f'relative_bound_{name}_at_{last:g}s')).removesuffix(' %')}"
            for name in sensitive) + " |")
    costs = _cost_keys(every_row)
    words = [key.removesuffix("_rms_deg") for key in costs]
    lines += ["", "## What the excitation costs (median RMS over the run; extra: over the same plant and estimator "
              "without excitation)", "", "| plant | excitation | estimator | "
              + " | ".join(f"{word} deg" for word in words) + " | " + " | ".join(f"extra {word}" for word in words)
              + " |", "|---|---|---|" + "---:|" * (2 * len(words))]
    for (plant, excitation, estimator), f in by_cell.items():
        quiet = by_cell.get((plant, "none", estimator))
        extra = [f[k] - quiet[k] if quiet else math.nan for k in costs]
        lines.append(f"| {plant} | {excitation} | {estimator} | " + " | ".join(f"{f[k]:.2f}" for k in costs) + " | "
                     + " | ".join(f"{e:+.2f}" for e in extra) + " |")
    surfaces = _surfaces(every_row)
    lines += ["", "## What the surfaces move on their own (median share of each one's variance that the true state "
              "does not explain; of it, what the pilot, the reference model and the excitation command, and what "
              "the measurement noise fed back through the state filter explains beyond them)", "",
              "| plant | excitation | estimator | "
              + " | ".join(f"{surface} own | commanded | noise fed back" for surface in surfaces) + " |",
              "|---|---|---|" + "---:|" * (3 * len(surfaces))]
    for (plant, excitation, estimator), f in by_cell.items():
        lines.append(f"| {plant} | {excitation} | {estimator} | "
                     + " | ".join("-" if math.isnan(f[key]) else f"{100 * f[key]:.1f} %"
                                  for key in own_motion_keys(surfaces)) + " |")
    for (plant, excitation, estimator), f in by_cell.items():
        if estimator != "mv":
            continue
        lines += ["", f"## MV, {plant} plant, excitation {excitation}: fraction of seeds within 10 % of the reachable "
                  "model", "", "| parameter | " + " | ".join(f"{t:g} s" for t in checkpoints) + " |",
                  "|---|" + "---:|" * len(checkpoints)]
        for name, fractions in f["within"].items():
            mark = " (sensitive)" if name in sensitive else ""
            lines.append(f"| {name}{mark} | " + " | ".join(_percent(fractions[t]) for t in checkpoints) + " |")
        lines.append(f"| **all {len(sensitive)} sensitive** | " + " | ".join(_percent(f[f"all_within_at_{t:g}s"])
                                                            for t in checkpoints) + " |")
    lines += ["", *prediction_report(rows_by_cell)]
    lines += ["", "## MV against its targets: the bound, WLS and 10 % of the reachable model", ""]
    lines += floor_checks(by_cell, checkpoints, rows_by_cell)
    return "\n".join(lines) + "\n", {"|".join(cell): figures for cell, figures in by_cell.items()}


#: The validation fits the report shows: (group, time label); :data:`RANKED_BY` ranks the estimators.
PREDICTION_COLUMNS = (("regime", "at_20s"), ("regime", "at_60s"), ("regime", "end"), ("other", "end"),
                      ("small", "end"))
RANKED_BY = ("regime", "end")
#: Attitude states are left out of the ranking: their segments integrate the rates' errors (the bank
#: is the integral of the roll rate) and the spiral's slow drift, so they would count those twice.
ATTITUDES = ("phi", "theta", "psi")
#: Margins beyond this many points are shown as such (a diverged model's fit is -1e12).
SHOWN_POINTS = 999.0


def _fit_states(rows: list[dict], group: str) -> list[str]:
    prefix = f"fit_trim_{group}_"
    return [key[len(prefix):-len("_end")] for key in rows[0] if key.startswith(prefix) and key.endswith("_end")]


def prediction_figures(rows: list[dict]) -> dict:
    """Per (group, time label) of :data:`PREDICTION_COLUMNS`: the median over the seeds of the
    identified model's validation fit minus the trim model's, per state (a run that did not
    complete counts as minus infinity), the trim model's fit itself and the reachable model's
    margin at the end."""
    figures = {}
    for group, label in PREDICTION_COLUMNS:
        states = _fit_states(rows, group)
        if not states:
            continue
        margin = [_median_counting_failures(_scored(rows, f"fit_identified_{group}_{state}_{label}", failed=-math.inf)
                                            - column_values(rows, f"fit_trim_{group}_{state}_{label}"))
                  for state in states]
        trim = [_median(rows, f"fit_trim_{group}_{state}_{label}") for state in states]
        figures[(group, label)] = {
            "states": states, "margin": margin, "trim": trim,
            "reachable": [_median(rows, f"fit_reachable_{group}_{state}_{label}") - t
                          for state, t in zip(states, trim, strict=True)],
            "output_error": [_median(rows, f"fit_best_output_error_training_{group}_{state}") - t
                             if label == "end" else math.nan for state, t in zip(states, trim, strict=True)]}
    return figures


def _points(values) -> str:
    def point(v):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "failed"
        return f"{v:+.1f}" if abs(v) <= SHOWN_POINTS else f"{'<-' if v < 0 else '>+'}{SHOWN_POINTS:g}"

    return "/".join(point(v) for v in values)


def _ranking_margin(figures: dict) -> float:
    """The mean margin over the non-attitude states of :data:`RANKED_BY`, the higher the better."""
    ranked = figures[RANKED_BY]
    return float(np.mean([m for state, m in zip(ranked["states"], ranked["margin"], strict=True)
                          if state not in ATTITUDES]))


def prediction_report(rows_by_cell: dict) -> list[str]:
    """The validation-fit table: per plant and excitation the trim model's fit, then each estimator's
    margin over it, ranked by the regime flown at the end."""
    by_cell = {cell: prediction_figures(rows) for cell, rows in rows_by_cell.items() if _fit_states(rows, "regime")}
    if not by_cell:
        return []
    any_cell = next(iter(by_cell.values()))
    states = "/".join(any_cell[("regime", "end")]["states"])
    columns = [key for key in PREDICTION_COLUMNS if key in any_cell]
    header = " | ".join(f"{group} at {'the end' if label == 'end' else label[3:-1] + ' s'}" for group, label in columns)
    ranked_states = "/".join(state for state in any_cell[RANKED_BY]["states"] if state not in ATTITUDES)
    default = Scenario().estimator.method
    lines = ["## What the models predict: validation fit on fresh flights", "",
             "Each model simulated in 10 s segments from the true state on validation flights of the aircraft as it "
             "is (regime: fresh realisations of the flight's excitation; other: the other waveforms; small: half the "
             f"amplitude), fit % per state ({states}). First line of each plant and excitation: the trim model's fit; "
             "then the median over the seeds of each estimator's model's fit minus the trim model's, points, ranked "
             f"by the regime flown at the end (the mean over {ranked_states}: the attitude angle integrates its rate's "
             "error); last, the same margin of the best models of the training flights of the default estimator "
             f"({default}, or the first): the reachable (equation-error) model, and with --ceilings the output-error "
             "one (at the end only).", "",
             f"| plant | excitation | rank | model | {header} |", "|---|---|---:|---|" + "---:|" * len(columns)]
    plants = sorted({(plant, excitation) for plant, excitation, _ in by_cell})
    for plant, excitation in plants:
        mine = {estimator: f for (p, e, estimator), f in by_cell.items() if (p, e) == (plant, excitation)}
        first = next(iter(mine.values()))
        lines.append(f"| {plant} | {excitation} | | trim model (fit %) | "
                     + " | ".join("/".join(f"{v:.1f}" for v in first[key]["trim"]) for key in columns) + " |")
        ranked = sorted(mine, key=lambda name: -_ranking_margin(mine[name]))
        for rank, estimator in enumerate(ranked, 1):
            lines.append(f"| {plant} | {excitation} | {rank} | {estimator} | "
                         + " | ".join(_points(mine[estimator][key]["margin"]) for key in columns) + " |")
        trained = default if default in mine else ranked[0]
        for ceiling, name in (("reachable", "reachable model"), ("output_error", "best output-error model")):
            values = [mine[trained][key][ceiling] for key in columns]
            if not all(np.isnan(v).all() for v in map(np.array, values)):
                lines.append(f"| {plant} | {excitation} | | {name} of {trained}'s training flights | "
                             + " | ".join(_points(v) for v in values) + " |")
    return lines


def median_difference_interval(a: np.ndarray, b: np.ndarray, *, resamples: int = 4000,
                               seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of median(a) - median(b) for independent samples (the two
    estimators fly different loops, so their seeds are not paired); a failure's infinity counts."""
    rng = np.random.default_rng(seed)
    a, b = np.sort(a), np.sort(b)       # the results' row order is the order runs finished in
    differences = [np.median(rng.choice(a, a.size)) - np.median(rng.choice(b, b.size)) for _ in range(resamples)]
    low, high = np.nanpercentile(differences, [2.5, 97.5])
    return float(low), float(high)


def floor_checks(by_cell: dict, checkpoints: list[float], rows_by_cell: dict) -> list[str]:
    """One line per floor: what was measured, and whether it holds (with the bootstrap interval of
    the MV-WLS difference, so that a reader sees whether 100 seeds decide it)."""
    lines = []
    sensitive = sensitive_names(row.get("sensitive_parameters") for rows in rows_by_cell.values() for row in rows)

    def verdict(ok: bool) -> str:
        return "holds" if ok else "**does not hold**"

    at60 = "at_60s" if 60.0 in checkpoints else None
    for (plant, excitation, estimator), f in by_cell.items():
        if estimator == "mv" and excitation != "none" and at60:
            ok = f[f"worst_bound_{at60}"] <= 0.15 and f["tracking_ratio"] <= 0.15
            lines.append(f"- {plant}, {excitation}: worst sensitive bound at 60 s {_percent(f[f'worst_bound_{at60}'])} "
                         f"(floor 15 %), tracking {f['tracking_ratio']:.3f} (floor 0.15): {verdict(ok)}.")
    last = f"at_{checkpoints[-1]:g}s"
    for (plant, excitation, estimator), f in by_cell.items():
        if estimator != "mv":
            continue
        wls = by_cell.get((plant, excitation, "wls"))
        if wls:
            ok = f[f"worst_error_{last}"] <= wls[f"worst_error_{last}"]
            low, high = median_difference_interval(
                *(_scored(rows_by_cell[(plant, excitation, name)], f"worst_sensitive_error_{last}", failed=math.inf)
                  for name in ("mv", "wls")))
            lines.append(f"- {plant}, {excitation}: MV's median worst sensitive error "
                         f"{_percent(f[f'worst_error_{last}'])}, WLS's {_percent(wls[f'worst_error_{last}'])} "
                         f"(MV no worse): {verdict(ok)}; MV - WLS, 95 % bootstrap interval "
                         f"{100 * low:+.0f}..{100 * high:+.0f} points.")
        if excitation != "none":
            ratio = f[f"worst_error_{last}"] / f[f"worst_bound_{last}"]
            lines.append(f"- {plant}, {excitation}: MV's median worst sensitive error over the median worst bound "
                         f"{ratio:.2f} (floor {BOUND_FACTOR}): {verdict(ratio <= BOUND_FACTOR)}.")
            if plant == "jsbsim":
                fraction = f[f"all_within_{last}"]
                lines.append(f"- jsbsim, {excitation}: all {len(sensitive)} sensitive parameters within 10 % of "
                             f"the reachable model in {_percent(fraction)} of the seeds at {checkpoints[-1]:g} s "
                             "(floor 70 %; "
                             f"at 20 s {_percent(f.get('all_within_at_20s', math.nan))}, at 60 s "
                             f"{_percent(f.get('all_within_at_60s', math.nan))}): {verdict(fraction >= 0.7)}.")
    return lines


def across_aircraft_report(studies: dict) -> str:
    """The table across aircraft: per aircraft ``name -> (base scenario, results table)``, each
    excited JSBSim cell's completed runs, its sensitive parameters within 10 % of the reachable model
    at the end, the worst sensitive bound at 60 s, tracking, and the validation fit at the end
    against the trim model's (regime flown and other waveforms)."""
    axis = next(iter(studies.values()))[0].axis if studies else None
    scored = "/".join(state for state in axis.states if state != axis.kinematic_state) if axis else ""
    lines = ["# Closed-loop study across aircraft" + (f", {axis.name} axis" if axis else ""), "",
             "Each aircraft at its default condition, the default scenario, JSBSim, with the designed excitation; "
             "medians over the seeds. Sensitive parameters: those each aircraft's flights determine. Fit: the "
             f"identified model's validation fit at the end minus the trim model's, points, {scored}.", "",
             "| aircraft | condition | estimator | runs (completed) | sensitive | all within 10 % at the end | "
             "worst bound at 60 s | tracking | fit, regime | fit, other |",
             "|---|---|---|---:|---|---:|---:|---:|---:|---:|"]
    for name, (base, table) in studies.items():
        rows_by_cell = cells(table.rows)
        for (plant, excitation, estimator), rows in rows_by_cell.items():
            if plant != "jsbsim" or excitation == "none":
                continue
            f = cell_figures(rows)
            ends = reported_checkpoints(f)
            last = f"at_{ends[-1]:g}s" if ends else None
            fits = prediction_figures(rows)
            fit = [_points(fits[(group, "end")]["margin"][:3]) if (group, "end") in fits else "-"
                   for group in ("regime", "other")]
            sensitive = " ".join(sensitive_names(row.get("sensitive_parameters") for row in rows))
            lines.append(f"| {name} | {base.flight.condition.label} | {estimator} | {f['runs']} ({f['completed']}) | "
                         f"{sensitive} | {_percent(f[f'all_within_{last}']) if last else '-'} | "
                         f"{_percent(f.get('worst_bound_at_60s', math.nan))} | {f['tracking_ratio']:.3f} | "
                         f"{fit[0]} | {fit[1]} |")
    return "\n".join(lines) + "\n"
