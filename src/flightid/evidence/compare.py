"""Every estimator on one scenario and one noise draw, in the form of the paper's comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightid.axes import STATE_WORDS
from flightid.evidence.flights import fly_once
from flightid.evidence.plots import plot_parameters, plot_roll_rate, tracking_figure_name
from flightid.files import write_text_atomic
from flightid.testbed import interruption
from flightid.testbed.parts import measurement_noise, truth_for
from flightid.testbed.run_folder import write_json_atomic
from flightid.testbed.scenario import Scenario


def compare_estimators(scenario: Scenario, *, methods: list[str], out: Path, progress_for=None) -> str:
    """Fly ``scenario`` once per method (same truth, same noise) and write the comparison into ``out``.

    ``progress_for(label)`` makes a progress callable for each run (see
    :func:`~flightid.evidence.flights.fly_once`). Returns the comparison table (markdown) that is
    also written to ``comparison.md``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenario.save(out / "config.toml")
    truth = truth_for(scenario)
    noise = measurement_noise(scenario, n_states=truth.A.shape[0])
    results, summaries = {}, {}
    for method in methods:
        run = scenario.replace(estimator={"method": method, "options": {} if method != scenario.estimator.method
                                          else scenario.estimator.options})
        label = f"compare {method}"
        results[method], summaries[method] = fly_once(run, out=out / method, label=label, truth=truth, noise=noise,
                                                      progress=progress_for(label) if progress_for else None)
        if interruption.requested():          # the runs so far are kept and compared
            break
    table = comparison_table(summaries)
    write_text_atomic(out / "comparison.md", table + "\n")
    write_json_atomic(out / "summary.json", {"methods": list(summaries), "runs": summaries})
    labelled = {legend_label(method, summaries[method]): result for method, result in results.items()}
    failed = [label for label, method in zip(labelled, results, strict=True) if run_verdict(summaries[method]) != "yes"]
    plot_parameters(labelled, path=out / "parameters.png", failed=failed)
    plot_roll_rate(labelled, path=out / tracking_figure_name(scenario.axis))
    return table


def comparison_table(summaries: dict) -> str:
    """Per parameter: the trim and reachable values, the bound on the same scale, and each method's
    scale-aware error (error x regressor RMS / RMS step of its row, evaluation.py), the smallest in bold and
    counted; then each method's worst sensitive relative error against the reachable model beside
    the bound, its median scale-aware error and its tracking. A run stopped before its first
    identified pair has no scores: the table says so."""
    methods = list(summaries)
    unscored = [m for m in methods if "scaled_error" not in summaries[m]["parameters"]]
    if unscored:
        return (f"No comparison: {', '.join(unscored)} ended before identifying a pair "
                f"({'; '.join(summaries[m]['end_reason'] for m in unscored)}).")
    first = summaries[methods[0]]["parameters"]
    scaled = np.array([summaries[m]["parameters"]["scaled_error"] for m in methods])
    best = np.argmin(scaled, axis=0)
    lines = ["Scale-aware error of each parameter at the end (error x regressor RMS / RMS step of its row; the "
             "reachable model and the bound, on the same scale, are the first method's run).", "",
             "| parameter | trim | reachable | bound (scale-aware) | " + " | ".join(methods) + " | most accurate |",
             "|---|---:|---:|---:|" + "---:|" * len(methods) + "---|"]
    for j, name in enumerate(first["names"]):
        cells = [f"**{scaled[i, j]:.4f}**" if i == best[j] else f"{scaled[i, j]:.4f}" for i in range(len(methods))]
        values = f"{first['true'][j]:.4f} | {first['reachable'][j]:.4f} | {first['scaled_bound'][j]:.4f}"
        lines.append(f"| {name} | {values} | " + " | ".join(cells) + f" | {methods[best[j]]} |")
    wins = [int(np.sum(best == i)) for i in range(len(methods))]
    lines.append("| **most accurate on** | | | | " + " | ".join(f"{w} of {len(first['names'])}" for w in wins) + " | |")

    def row(label, values):
        lines.append(f"| {label} | | | | " + " | ".join(values) + " | |")

    row("worst sensitive error vs reachable (its bound)", [
        f"{100 * s['identification']['worst_sensitive_relative_error_vs_reachable'][-1]:.1f} % "
        f"({100 * s['identification']['worst_sensitive_relative_bound'][-1]:.1f} %)" for s in summaries.values()])
    row("median scale-aware error", [f"{s['identification']['median_scaled_error'][-1]:.4f}"
                                     for s in summaries.values()])
    tracked = next(iter(summaries.values()))["tracking"]["state"] if summaries else "p"
    rate = STATE_WORDS.get(tracked, tracked).replace(" ", "-")
    row(f"{rate} RMS error / model RMS (after 15 s)", [
        "-" if s["tracking"].get("relative_rms_error_after_15s") is None
        else f"{s['tracking']['relative_rms_error_after_15s']:.3f}" for s in summaries.values()])
    if all("prediction" in s for s in summaries.values()):
        row("validation fit at the end minus the trim model's, regime flown (points)", [
            "/".join(f"{i - t:+.1f}" for i, t in zip(s["prediction"]["fit_percent"]["identified"][-1][0],
                                                     s["prediction"]["fit_percent"]["trim"][-1][0], strict=True))
            for s in summaries.values()])
    row("completed", [run_verdict(s) for s in summaries.values()])
    return "\n".join(lines)


#: A run whose worst sensitive parameter ends further than this (relative) from the reachable model
#: has diverged, whatever its tracking says.
DIVERGED_RELATIVE_ERROR = 1.0


def run_verdict(summary: dict) -> str:
    """"yes", "no: why", or "yes, diverged" for a run that completed with its worst sensitive
    parameter more than :data:`DIVERGED_RELATIVE_ERROR` from the reachable model."""
    if not summary["completed"]:
        return f"no: {summary['end_reason']}"
    worst = summary.get("identification", {}).get("worst_sensitive_relative_error_vs_reachable")
    if worst and worst[-1] > DIVERGED_RELATIVE_ERROR:
        return f"yes, **diverged** (worst {100 * worst[-1]:.0f} %)"
    return "yes"


def legend_label(method: str, summary: dict) -> str:
    """The method's name in the comparison's figures, marked as :func:`run_verdict` judges its run:
    "(diverged)" or "(stopped at T s)"."""
    if not summary["completed"]:
        return f"{method} (stopped at {summary['duration_s']:g} s)"
    return f"{method} (diverged)" if run_verdict(summary) != "yes" else method
