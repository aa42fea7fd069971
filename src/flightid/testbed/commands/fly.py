"""``flightid fly`` (the main job) and ``flightid compare``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from flightid.errors import InputError
from flightid.testbed.scenario import PLANTS, Scenario


def add_scenario_options(parser: argparse.ArgumentParser, *, estimator: bool = True) -> None:
    """Options that override the scenario (its file, or the paper's FC2 defaults)."""
    from flightid.identification import METHODS

    parser.add_argument("--config", type=Path, help="scenario TOML file (a run folder's config.toml re-runs it)")
    parser.add_argument("--plant", choices=PLANTS, help="nonlinear JSBSim F-16 (default) or the linear FC2 truth model")
    if estimator:
        parser.add_argument("--estimator", choices=METHODS, help="identifier (default mv: minimum variance)")
    parser.add_argument("--duration", type=float, help="simulated seconds (default 60)")
    parser.add_argument("--seed", type=int, help="measurement-noise seed (default 0)")
    parser.add_argument("--noise-scale", type=float, help="multiply the noise standard deviations (default 1)")
    parser.add_argument("--fault", action="append", default=[], metavar="KEY=VALUE",
                        help="a [faults] setting, e.g. outlier_rate=0.02 or aileron_effectiveness=0.5 (repeatable)")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<command>-<time>)")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    scenario = Scenario.load(args.config) if args.config else Scenario()
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration {args.duration}: expected a number of seconds > 0")
    flight = {k: v for k, v in (("plant", args.plant), ("duration_s", args.duration), ("seed", args.seed)) if v is not None}
    estimator = {"method": args.estimator} if getattr(args, "estimator", None) else {}
    noise = {"scale": args.noise_scale} if args.noise_scale is not None else {}
    telemetry = {}
    if getattr(args, "mavlink", None) is not None:
        telemetry["mavlink"] = args.mavlink
        telemetry["realtime"] = 1.0 if args.realtime is None else args.realtime
    elif getattr(args, "realtime", None) is not None:
        telemetry["realtime"] = args.realtime
    if getattr(args, "tlog", None):
        telemetry["tlog"] = str(args.tlog)
    scenario = scenario.replace(flight=flight, estimator=estimator, noise=noise, telemetry=telemetry)
    return with_faults(scenario, args.fault) if args.fault else scenario


def with_faults(scenario: Scenario, settings: list[str]) -> Scenario:
    """``--fault KEY=VALUE`` settings on top of the scenario's [faults] table (TOML values)."""
    import dataclasses
    import tomllib

    from flightid.testbed.faults import Faults
    from flightid.testbed.scenario import section_from_table

    table = dataclasses.asdict(scenario.faults)
    for setting in settings:
        key, equals, text = setting.partition("=")
        if not equals or not key:
            raise InputError(f"--fault {setting}: expected KEY=VALUE, e.g. outlier_rate=0.02")
        try:
            table[key] = tomllib.loads(f"value = {text}")["value"]
        except tomllib.TOMLDecodeError:
            table[key] = text                       # a bare word, such as a state name
    faults = section_from_table(Faults, table, "--fault")
    return dataclasses.replace(scenario, faults=faults)


def methods_from(text: str | None, *, allowed, option: str = "--estimators") -> list[str]:
    """A comma-separated list of methods, each one of ``allowed`` (all of them when ``text`` is empty)."""
    methods = text.split(",") if text else list(allowed)
    unknown = [m for m in methods if m not in allowed]
    if unknown:
        raise InputError(f"{option}: unknown {', '.join(unknown)}; expected some of: {', '.join(allowed)}")
    return methods


def default_out(command: str) -> Path:
    return Path("runs") / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}"


def fly_once(scenario: Scenario, *, out: Path, label: str, truth=None, noise=None, quiet: bool = False):
    """Run ``scenario`` into the run folder ``out``; return (result, summary)."""
    from flightid.testbed.loop import ClosedLoop
    from flightid.testbed.plots import plot_parameters, plot_roll_rate
    from flightid.testbed.run_folder import RunRecorder

    loop = ClosedLoop(scenario, truth=truth, noise=noise)
    recorder = RunRecorder(out, scenario)
    observers = [recorder]
    link = None
    if scenario.telemetry.mavlink or scenario.telemetry.tlog:
        from flightid.testbed.telemetry_observer import TelemetryObserver

        link = TelemetryObserver.from_scenario(scenario, loop)
        observers.append(link)
    bar = None if quiet else _progress(scenario, label)
    try:
        result = loop.run(observers=tuple(observers), progress=bar)
    finally:
        if bar is not None:
            bar.close()
        if link is not None:
            link.close()
    summary = recorder.finish(result, extra={"telemetry": link.report()} if link is not None else None)
    results = {label: result}
    plot_parameters(results, path=out / "parameters.png")
    plot_roll_rate(results, path=out / "roll_rate.png")
    return result, summary


def _progress(scenario: Scenario, label: str):
    from tqdm import tqdm

    dt = scenario.timing.dt_s
    bar = tqdm(total=scenario.flight.duration_s, desc=label, unit="sim s", leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")

    def update(k: int, n: int) -> None:
        if k % 5 == 0 or k == n:
            bar.update(k * dt - bar.n)

    update.close = bar.close
    return update


def format_summary(summary: dict) -> str:
    parameters = summary["parameters"]
    tracking = summary["tracking"]
    lines = [
        f"{summary['estimator']} on the {summary['plant']} plant, {summary['duration_s']:.1f} s, seed {summary['seed']}, "
        f"noise {', '.join(f'{s:g}' for s in summary['noise_std_deg'])} (p, r deg/s; beta, phi deg)"
        + ("" if summary["completed"] else f"  -- NOT COMPLETED: {summary['end_reason']}"),
        "",
        f"  {'parameter':<10}{'true':>11}{'final':>11}{'rel. error':>12}",
    ]
    for name, true, final, error in zip(parameters["names"], parameters["true"], parameters["final"],
                                        parameters["relative_error"]):
        lines.append(f"  {name:<10}{true:11.4f}{final:11.4f}{100 * error:11.1f}%")
    relative = tracking.get("roll_rate_relative_rms_error_after_15s")
    counts = summary["counts"]
    lines += [
        "",
        f"  roll-rate tracking after 15 s: RMS error {np.degrees(tracking['roll_rate_rms_error_after_15s'] or 0):.3f} deg/s, "
        f"model RMS {np.degrees(tracking['roll_rate_model_rms'] or 0):.3f} deg/s"
        + (f", ratio {relative:.3f}" if relative is not None else ""),
        f"  identifications {counts['identifications']}, adaptations {counts['adaptations']} "
        f"(kept previous gains {counts['kept_previous_gains']}), saturated {100 * summary['saturation_fraction']:.1f}% of samples",
    ]
    lines.append(f"  measurements missing {counts['missing_measurements']}, rejected by the gate "
                 f"{counts['rejected_measurements']}; estimator resets {counts['estimator_resets']}, "
                 f"change detections {counts['change_detections']}, divergence warnings {counts['divergence_warnings']}")
    if "telemetry" in summary:
        lines.append(f"  telemetry: {summary['telemetry']}")
    return "\n".join(lines)


def run_fly(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    out = args.out or default_out("fly")
    result, summary = fly_once(scenario, out=out, label=f"fly {scenario.estimator.method}/{scenario.flight.plant}")
    print(format_summary(summary))
    print(f"\nwrote {out}/: config.toml, history.csv, summary.json, parameters.png, roll_rate.png")
    if result.end_reason.startswith("interrupted"):
        return 130
    return 0


def run_compare(args: argparse.Namespace) -> int:
    from flightid.identification import METHODS
    from flightid.testbed.compare import compare_estimators

    scenario = scenario_from_args(args)
    methods = methods_from(args.estimators, allowed=METHODS)
    out = args.out or default_out("compare")
    table = compare_estimators(scenario, methods=methods, out=out)
    print(table)
    print(f"\nwrote {out}/: comparison.md, summary.json, parameters.png, roll_rate.png and one run folder per estimator")
    return 0


def add_parsers(subparsers) -> None:
    fly = subparsers.add_parser(
        "fly", help="fly the adaptive model-following loop (JSBSim F-16, MV identifier by default)",
        description="Fly the paper's FC2 experiment: identify the lateral model on-line, adapt the model-following "
        "controller to the estimates, follow the reference model. Writes a run folder.")
    add_scenario_options(fly)
    fly.add_argument("--mavlink", nargs="?", const="udpout:127.0.0.1:14550", default=None, metavar="URL",
                     help="stream MAVLink telemetry (default URL udpout:127.0.0.1:14550, where QGroundControl listens)")
    fly.add_argument("--realtime", type=float, default=None, metavar="FACTOR",
                     help="pace simulated time to the wall clock (1 = real time; default 1 with --mavlink, else 0 = as fast as possible)")
    fly.add_argument("--tlog", type=Path, help="record every MAVLink message sent to this .tlog file")
    fly.set_defaults(func=run_fly)

    compare = subparsers.add_parser(
        "compare", help="every estimator on the same scenario and noise draw, in the paper's comparison form",
        description="Fly the same scenario with each estimator on the same measurement-noise draw and compare their "
        "final parameter errors (which method is most accurate on each parameter, and how often).")
    add_scenario_options(compare, estimator=False)
    compare.add_argument("--estimators", help="comma-separated methods (default: all)")
    compare.set_defaults(func=run_compare)
