"""Every estimator on one scenario and one noise draw, in the form of the paper's comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightid.testbed.flights import fly_once
from flightid.testbed.loop import measurement_noise, truth_for
from flightid.testbed.plots import plot_parameters, plot_roll_rate
from flightid.testbed.run_folder import write_json_atomic
from flightid.testbed.scenario import Scenario


def compare_estimators(scenario: Scenario, *, methods: list[str], out: Path, progress_for=None) -> str:
    """Fly ``scenario`` once per method (same truth, same noise) and write the comparison into ``out``.

    ``progress_for(label)`` makes a progress callable for each run (see
    :func:`~flightid.testbed.flights.fly_once`). Returns the comparison table (markdown) that is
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
    table = comparison_table(summaries)
    (out / "comparison.md").write_text(table + "\n")
    write_json_atomic(out / "summary.json", {"methods": methods, "runs": summaries})
    plot_parameters(results, path=out / "parameters.png")
    plot_roll_rate(results, path=out / "roll_rate.png")
    return table


def comparison_table(summaries: dict) -> str:
    """Final relative error per parameter and method, the most accurate method, and the win count."""
    methods = list(summaries)
    first = summaries[methods[0]]["parameters"]
    errors = np.array([summaries[m]["parameters"]["relative_error"] for m in methods])
    best = np.argmin(errors, axis=0)
    lines = ["| parameter | true | " + " | ".join(methods) + " | most accurate |",
             "|---|---:|" + "---:|" * len(methods) + "---|"]
    for j, name in enumerate(first["names"]):
        cells = [f"**{100 * errors[i, j]:.1f}%**" if i == best[j] else f"{100 * errors[i, j]:.1f}%"
                 for i in range(len(methods))]
        lines.append(f"| {name} | {first['true'][j]:.4f} | " + " | ".join(cells) + f" | {methods[best[j]]} |")
    wins = [int(np.sum(best == i)) for i in range(len(methods))]
    lines.append("| **most accurate on** | | " + " | ".join(f"{w} of {len(first['names'])}" for w in wins) + " | |")
    tracking = []
    for m in methods:
        ratio = summaries[m]["tracking"].get("roll_rate_relative_rms_error_after_15s")
        tracking.append("-" if ratio is None else f"{ratio:.3f}")
    lines.append("| roll-rate RMS error / model RMS (after 15 s) | | " + " | ".join(tracking) + " | |")
    lines.append("| completed | | " + " | ".join("yes" if summaries[m]["completed"] else "no" for m in methods)
                 + " | |")
    return "\n".join(lines)
