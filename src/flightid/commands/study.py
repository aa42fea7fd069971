"""``flightid study``: Monte Carlo evidence for the identifiers, open loop on the linear FC2 truth
model, or (``--closed-loop``) in the adaptive loop on both plants, with and without excitation."""

from __future__ import annotations

import argparse

from flightid.commands.options import (
    ProgressBar,
    add_estimator_option,
    add_out_option,
    add_parallel_options,
    add_truth_model_options,
    comma_separated,
    comma_separated_numbers,
    estimators,
    out_folder,
    truth_model_from_args,
    truth_model_scenario,
    with_faults,
    workers,
)
from flightid.errors import InputError
from flightid.evidence.variants import CLOSED_LOOP_ESTIMATORS, OPEN_LOOP_ESTIMATORS

#: Report times, s, kept where they fit the run (the run's end is always one).
HORIZONS_S = (20.0, 60.0, 300.0)
#: The open-loop study's own options, and their defaults (None on the parser: given or not).
OPEN_LOOP_DEFAULTS = {"horizons": None, "noise_scales": "0.5,1,2", "rudder_amplitude_deg": 2.0}


def _floats(text: str, option: str) -> tuple[float, ...]:
    return tuple(comma_separated_numbers(text, option))


def horizons(args: argparse.Namespace) -> tuple[float, ...]:
    """``--horizons``, or the default report times that fit ``--duration``, ending with it."""
    if args.horizons:
        return _floats(args.horizons, "--horizons")
    return tuple(h for h in HORIZONS_S if h < args.duration) + (args.duration,)


def _names(text: str, option: str) -> tuple[str, ...]:
    names = tuple(comma_separated(text))
    if not names:
        raise InputError(f"{option} {text!r}: expected comma-separated names")
    return names


def run_study_command(args: argparse.Namespace) -> int:
    if args.closed_loop:
        return run_closed_loop_study_command(args)
    from flightid.evidence.study import StudyConfig, run_study, write_study

    closed_only = next((name for name in ("fault", "ceilings", "dask") if getattr(args, name)), None)
    if closed_only:
        raise InputError(f"--{closed_only} is an option of the closed-loop study "
                         "(--closed-loop); the open-loop study flies the linear model without faults, in local "
                         "processes")

    for name, default in OPEN_LOOP_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)
    config = StudyConfig(
        runs=200 if args.runs is None else args.runs, duration_s=args.duration, horizons_s=horizons(args),
        noise_scales=_floats(args.noise_scales, "--noise-scales"), variants=tuple(estimators(args)),
        rudder_amplitude_deg=args.rudder_amplitude_deg, first_seed=args.seed, workers=workers(args),
        initial_fraction=args.initial_fraction)
    config.check()
    out = out_folder(args)
    truth = truth_model_from_args(args)
    with ProgressBar(total=config.runs * len(config.noise_scales), desc="study", unit="run") as bar:
        result = run_study(truth, config, progress=lambda done, _: bar.to(done))
    if result is None:
        return 0                        # interrupted before the first noise level finished: nothing to report
    paths = write_study(result, out)
    print(paths[0].read_text())
    print(f"wrote {out}/: " + ", ".join(p.name for p in paths))
    return 0


def run_closed_loop_study_command(args: argparse.Namespace) -> int:
    """The closed-loop study of ``--aircraft`` (several, comma-separated: one study each, in a
    folder of its own under ``--out``, and a table across them)."""
    from flightid.evidence.closed_loop_study import across_aircraft_report
    from flightid.files import write_text_atomic

    names = comma_separated(args.aircraft) or [args.aircraft]
    if len(names) == 1:
        args.aircraft = names[0]
        return _closed_loop_study(args)[0]
    if args.out is None:
        raise InputError("--aircraft: several aircraft need --out, the folder their studies go in")
    out, studies = args.out, {}
    for name in names:
        one = argparse.Namespace(**{**vars(args), "aircraft": name, "out": out / name})
        studies[name] = _closed_loop_study(one)[1]
    report = across_aircraft_report(studies)
    write_text_atomic(out / "aircraft.md", report)
    print(report)
    print(f"studies of {', '.join(names)} in {out}/; the table across them in {out}/aircraft.md")
    return 0


def _closed_loop_study(args: argparse.Namespace):
    """(exit status, (the base scenario, the results table)) of one aircraft's closed-loop study."""
    from flightid.evidence.closed_loop_study import ClosedLoopStudyConfig, closed_loop_report, run_closed_loop_study
    from flightid.files import write_text_atomic
    from flightid.testbed.run_folder import write_json_atomic

    if args.resume and args.out is None:
        raise InputError("--resume: give --out, the folder of the study to continue")
    given = [name for name in OPEN_LOOP_DEFAULTS if getattr(args, name) is not None]
    if given:
        raise InputError(f"--closed-loop: --{given[0].replace('_', '-')} is an option of the open-loop study; "
                         "the closed loop flies the default scenario's inputs (use --excitations)")
    args.estimator_default = CLOSED_LOOP_ESTIMATORS
    config = ClosedLoopStudyConfig(runs=100 if args.runs is None else args.runs, duration_s=args.duration,
                                   plants=_names(args.plants, "--plants"),
                                   excitations=_names(args.excitations, "--excitations"),
                                   estimators=tuple(estimators(args)), first_seed=args.seed, workers=workers(args),
                                   dask=args.dask, ceilings=args.ceilings)
    config.check()
    out = out_folder(args)
    base = with_faults(truth_model_scenario(args).replace(estimator={"initial_fraction": args.initial_fraction}),
                       args.fault)
    total = config.runs * len(config.plants) * len(config.excitations) * len(config.estimators)
    with ProgressBar(total=total, desc="closed-loop study", unit="run") as bar:
        table = run_closed_loop_study(base, config, out=out, resume=args.resume,
                                      progress=lambda done, _: bar.to(done))
    flight = base.flight
    title = f"Closed-loop identification study, {flight.aircraft} {flight.airframe} airframe, {flight.condition.label}"
    report, figures = closed_loop_report(table, title=title, initial_fraction=args.initial_fraction)
    write_text_atomic(out / "closed_loop.md", report)
    write_json_atomic(out / "closed_loop.json", figures)
    print(report)
    print(f"{table.finished} of {total} runs in {out}/results.csv; report in {out}/closed_loop.md")
    return 0, (base, table)


def add_parsers(subparsers) -> None:
    study = subparsers.add_parser(
        "study", help="Monte Carlo study of every identifier on the linear truth model (open loop; FC2 by default)",
        description="Many noise seeds on one open-loop input history: bias, scatter and RMS error per parameter "
        "and method at fixed horizons, the paper's most-accurate count, scatter against the filters' predicted "
        "standard deviations, and the mean-square error against updates with its slope.")
    add_truth_model_options(study)
    add_estimator_option(study, default=OPEN_LOOP_ESTIMATORS, several=True)
    add_out_option(study, "study")
    study.add_argument("--runs", type=int, default=None,
                       help="noise seeds per noise level (default 200), or per cell with --closed-loop (default 100)")
    study.add_argument("--duration", type=float, default=300.0, metavar="SECONDS",
                       help="simulated time per run, s (default 300)")
    study.add_argument("--horizons", metavar="SECONDS,...",
                       help=f"report times, s, comma-separated (default {','.join(f'{h:g}' for h in HORIZONS_S)} "
                            "where they fit the run, and its end)")
    study.add_argument("--noise-scales", metavar="SCALE,...",
                       help="noise levels as multiples (dimensionless) of the default noise, comma-separated "
                            f"(default {OPEN_LOOP_DEFAULTS['noise_scales']})")
    study.add_argument("--rudder-amplitude-deg", type=float,
                       help=f"rudder square-wave amplitude, deg (default "
                            f"{OPEN_LOOP_DEFAULTS['rudder_amplitude_deg']:g})")
    study.add_argument("--initial-fraction", type=float, default=0.5, metavar="FRACTION",
                       help="every unknown starts at this fraction (dimensionless) of its true (trim) value "
                            "(default 0.5)")
    study.add_argument("--seed", type=int, default=0, help="first noise seed (default 0)")
    add_parallel_options(study)
    closed = study.add_argument_group("closed loop (seeds x plants x excitations x estimators, as a campaign)")
    closed.add_argument("--closed-loop", action="store_true",
                        help="fly the adaptive loop instead (default estimators "
                             f"{','.join(CLOSED_LOOP_ESTIMATORS)}); with --aircraft a,b,c, one study per aircraft "
                             "in a folder of its own under --out and a table across them (aircraft.md)")
    closed.add_argument("--plants", default="linear,jsbsim", metavar="PLANT,...",
                        help="plants of the cells, comma-separated (default linear,jsbsim)")
    closed.add_argument("--excitations", default="none,multisine", metavar="KIND,...",
                        help="excitation kinds of the cells, comma-separated (default none,multisine)")
    closed.add_argument("--resume", action="store_true", help="continue the study in --out")
    closed.add_argument("--fault", action="append", default=[], metavar="KEY=VALUE",
                        help="[faults] settings of every run, comma-separated or repeated, e.g. "
                             "aileron_effectiveness=0.5,aileron_loss_time_s=30 (times in s)")
    closed.add_argument("--ceilings", action="store_true",
                        help="also fit each run's best output-error model of its training flight and score it on "
                             "the validation flights (a least-squares fit per run)")
    study.set_defaults(func=run_study_command)
