"""``flightid fly`` (the main job) and ``flightid compare``.

The library is imported when a command runs, not when the parser is built: numba, SciPy, JSBSim
and matplotlib take seconds to import, and ``--help`` should not wait for them.
"""

from __future__ import annotations

import argparse
import math

from flightid.aircraft.condition import FlightCondition
from flightid.axes import STATE_WORDS, axis_named
from flightid.commands.options import (
    DEFAULTS,
    ProgressBar,
    add_estimator_option,
    add_flight_options,
    add_out_option,
    estimators,
    out_folder,
    scenario_from_args,
)
from flightid.identification.registry import METHODS
from flightid.testbed.scenario import Flight, Scenario

NUMBER_WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven",
                "twelve")


def progress_bar(scenario: Scenario, label: str):
    """A progress callable ``(k, n)`` for one run, a bar of simulated seconds; ``.close()`` ends it."""
    dt = scenario.timing.dt_s
    bar = ProgressBar(total=scenario.flight.duration_s, desc=label, unit="sim s",
                      bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")

    def update(k: int, n: int) -> None:
        if k % 5 == 0 or k == n:
            bar.to(k * dt)

    update.close = bar.close
    return update


def format_summary(summary: dict, *, flight: Flight | None = None) -> str:
    """The printed report of one run: the parameters against the trim and reachable models and the
    bound, then the loop's figures (evaluation.py says what each is). ``flight``: the run's
    [flight] table, whose aircraft and airframe the first line names."""
    parameters, tracking, identification = summary["parameters"], summary["tracking"], summary["identification"]
    sensitive = set(parameters.get("sensitive", ()))
    condition = FlightCondition.from_dict(summary["condition"]).label
    axis = axis_named(summary.get("axis", "lateral"))
    aircraft = f"{flight.aircraft} {flight.airframe} airframe at " if flight is not None else ""
    on_axis = "" if axis.name == "lateral" else f", {axis.name} axis"
    lines = [
        f"{summary['estimator']} on the {summary['plant']} plant, {aircraft}{condition}{on_axis}, "
        f"{summary['duration_s']:.1f} s, "
        f"seed {summary['seed']}, noise {', '.join(f'{s:g}' for s in summary['noise_std_deg'])} "
        f"({axis.describe_states()}), excitation {summary['excitation']['kind']}"
        + ("" if summary["completed"] else f"  -- NOT COMPLETED: {summary['end_reason']}"),
        "",
    ]
    if "reachable" in parameters:
        lines.append(f"  {'parameter':<12}{'trim':>9}{'reachable':>11}{'final':>10}{'+-2 sigma':>11}{'bound':>9}"
                     f"{'error vs reachable':>20}{'scale-aware':>13}")
        for i, name in enumerate(parameters["names"]):
            mark = " *" if name in sensitive else ""
            lines.append(f"  {name + mark:<12}{parameters['trim'][i]:9.4f}{parameters['reachable'][i]:11.4f}"
                         f"{parameters['final'][i]:10.4f}{2 * parameters['estimator_std'][i]:11.4f}"
                         f"{parameters['bound_std'][i]:9.4f}"
                         f"{100 * parameters['relative_error_vs_reachable'][i]:19.1f}%"
                         f"{parameters['scaled_error'][i]:13.4f}")
        worst = identification["worst_sensitive_relative_error_vs_reachable"][-1]
        count = len(sensitive)
        lines += ["", f"  * the {NUMBER_WORDS[count] if count < len(NUMBER_WORDS) else count} sensitive parameters: "
                  f"worst error vs reachable {100 * worst:.1f} % (its bound "
                  f"{100 * identification['worst_sensitive_relative_bound'][-1]:.1f} %), vs trim "
                  f"{100 * identification['worst_sensitive_relative_error_vs_trim'][-1]:.1f} %; median scale-aware "
                  f"error {identification['median_scaled_error'][-1]:.4f} (error x regressor RMS / RMS step of "
                  "its row)",
                  f"  surfaces RMS {axis.describe_values(identification['surface_rms_deg'])}, "
                  f"{axis.range_state[1]} RMS {identification[axis.range_state[1] + '_rms_deg']:.2f} deg",
                  "  surfaces' own motion (variance the state does not explain: commanded, noise fed back): "
                  + ", ".join(f"{name} {100 * own:.1f} % ({100 * commanded:.1f}, {100 * fed_back:.1f} %)"
                              for name, own, commanded, fed_back in zip(
                                  axis.inputs, identification["input_independent_share"],
                                  identification["input_commanded_share"], identification["input_fed_back_share"],
                                  strict=True))]
        if "prediction" in summary:
            lines += ["", *format_prediction(summary["prediction"]), ""]
    else:
        lines.append("  the run ended before the identifier absorbed a pair: nothing to score yet")
    relative = tracking.get("relative_rms_error_after_15s")
    counts = summary["counts"]
    degrees = 180.0 / math.pi
    rate = STATE_WORDS.get(tracking["state"], tracking["state"]).replace(" ", "-")
    lines += [
        f"  {rate} tracking after 15 s: the run ended before 15 s" if tracking["model_rms"] is None else
        f"  {rate} tracking after 15 s: RMS error {degrees * tracking['rms_error_after_15s']:.3f} "
        f"deg/s, model RMS {degrees * tracking['model_rms']:.3f} deg/s"
        + (f", ratio {relative:.3f}" if relative is not None else ""),
        f"  saturated {100 * summary['saturation_fraction']:.1f}% of samples",
        f"  identifications {counts['identifications']}, adaptations {counts['adaptations']} "
        f"(kept previous gains {counts['kept_previous_gains']})",
        f"  measurements missing {counts['missing_measurements']}, rejected by the gate "
        f"{counts['rejected_measurements']}; estimator resets {counts['estimator_resets']}, change detections "
        f"{counts['change_detections']}, stuck sensors {counts['stuck_detections']}, stuck surfaces "
        f"{counts['stuck_surface_detections']}, divergence warnings {counts['divergence_warnings']}",
    ]
    if "telemetry" in summary:
        lines += ["", summary["telemetry"]["table"]]
    return "\n".join(lines)


def fit_table(rows: list[tuple[str, list]], *, groups, states, flights: dict) -> list[str]:
    """Validation fits as a text table: one line per (label, fit (groups, n)), a column per group and state."""
    width = 7 * len(states)
    lines = [f"  {'':<32}" + "   ".join(f"{f'{g} ({len(flights[g])} flights)':>{width}}" for g in groups),
             f"  {'model':<32}" + "   ".join("".join(f"{s:>7}" for s in states) for _ in groups)]
    for label, values in rows:
        lines.append(f"  {label:<32}" + "   ".join("".join(f"{v:7.1f}" for v in row) for row in values))
    return lines


def format_prediction(prediction: dict) -> list[str]:
    """The validation-fit table of a run (``summary.json``'s ``prediction``): each model's simulation
    fit per group and state, at the checkpoints and the end, then the ceilings."""
    incomplete = "; ".join(f"{label}: {reason}" for label, reason in prediction.get("incomplete", {}).items())
    if not prediction["groups"]:
        return [f"  validation fit: none, no validation flight completed ({incomplete})"]
    fit, checkpoints, changed = prediction["fit_percent"], prediction["checkpoints_s"], prediction.get("changed_at_s")
    before = [i for i, t in enumerate(checkpoints) if changed is None or t < changed]
    rows = [("trim model" + (", before the change" if changed is not None else ""), fit["trim"][before[0]])
            ] if before else []
    if changed is not None:
        rows.append(("trim model, changed aircraft", fit["trim"][-1]))
    rows += [(f"identified at {t:g} s" + (" (end)" if i == len(checkpoints) - 1 else ""), fit["identified"][i])
             for i, t in enumerate(checkpoints)]
    rows += [("reachable model (end)", fit["reachable"][-1]), *prediction["ceilings_fit_percent"].items()]
    lines = [f"  validation fit, % (each model simulated in {prediction['segment_s']:g} s segments from the true state "
             "on fresh flights of the aircraft as it is; 100: perfect, 0: no better than predicting trim)",
             *fit_table(rows, groups=prediction["groups"], states=prediction["states"],
                        flights=prediction["manoeuvres"])]
    if changed is not None:
        lines.append(f"  (the aircraft changed at {changed:g} s: later checkpoints are scored on the changed "
                     "aircraft's flights; \"trim, changed\" is the trim model with the change in it)")
    if incomplete:
        lines.append(f"  (validation flights that did not complete, left out: {incomplete})")
    return lines


def run_fly(args: argparse.Namespace) -> int:
    from flightid.evidence.flights import fly_once

    scenario = scenario_from_args(args)
    out = out_folder(args)
    label = f"fly {scenario.estimator.method}/{scenario.flight.plant}"
    bar = progress_bar(scenario, label)
    try:
        _, summary = fly_once(scenario, out=out, label=label, progress=bar)
    finally:
        bar.close()
    print(format_summary(summary, flight=scenario.flight))
    figures = [name for name in ("parameters.png", "prediction.png", "roll_rate.png", "pitch_rate.png",
                                 "surfaces.png") if (out / name).exists()]
    print(f"\nwrote {out}/: config.toml, history.csv (columns: docs/run_folder.md), summary.json"
          + "".join(f", {name}" for name in figures))
    return 0


def run_compare(args: argparse.Namespace) -> int:
    from flightid.evidence.compare import compare_estimators

    scenario = scenario_from_args(args)
    methods = estimators(args)
    out = out_folder(args)
    bars = []

    def progress_for(label):
        bars.append(progress_bar(scenario, label))
        return bars[-1]

    try:
        table = compare_estimators(scenario, methods=methods, out=out, progress_for=progress_for)
    finally:
        for bar in bars:
            bar.close()
    print(table)
    figures = ", ".join(name for name in ("parameters.png", "roll_rate.png", "pitch_rate.png") if (out / name).exists())
    print(f"\nwrote {out}/: comparison.md, summary.json, {figures} and one run folder per estimator")
    return 0


def add_parsers(subparsers) -> None:
    fly = subparsers.add_parser(
        "fly", help="fly the adaptive model-following loop (JSBSim F-16, EKF identifier by default)",
        description="Fly the paper's FC2 experiment: identify the lateral model on-line, adapt the model-following "
        "controller to the estimates, follow the reference model. Writes a run folder.")
    add_flight_options(fly)
    add_estimator_option(fly, default=(DEFAULTS.estimator.method,), several=False)
    add_out_option(fly, "fly")
    link = fly.add_argument_group("telemetry")
    link.add_argument("--mavlink", nargs="?", const="udpout:127.0.0.1:14550", default=None, metavar="URL",
                      help="stream MAVLink telemetry (default URL udpout:127.0.0.1:14550, where QGroundControl "
                           "listens)")
    link.add_argument("--realtime", type=float, default=None, metavar="FACTOR",
                      help="pace simulated time to the wall clock (1 = real time; default 1 with --mavlink, "
                           "else 0 = as fast as possible)")
    link.add_argument("--tlog", help="record every MAVLink message sent to this .tlog file")
    fly.set_defaults(func=run_fly)

    compare = subparsers.add_parser(
        "compare", help="every estimator on the same scenario and noise draw, in the paper's comparison form",
        description="Fly the same scenario with each estimator on the same measurement-noise draw and compare their "
        "final parameter errors (which method is most accurate on each parameter, and how often).")
    add_flight_options(compare)
    add_estimator_option(compare, default=METHODS, several=True)
    add_out_option(compare, "compare")
    compare.set_defaults(func=run_compare)
