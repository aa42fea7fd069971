"""``flightid linearize`` and ``flightid validate``: build and check the truth model."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flightid.axes import AXES
from flightid.commands.options import (
    add_out_option,
    add_truth_model_options,
    comma_separated,
    comma_separated_numbers,
    out_folder,
    truth_model_from_args,
    truth_model_scenario,
)
from flightid.errors import InputError

#: ``flightid validate``'s doublet amplitudes, deg, and excitation scales by default.
EXCITATION_SCALES = (0.0, 0.5, 1.0, 1.5)


def format_matrix(name: str, matrix: np.ndarray, rows, columns) -> str:
    lines = [f"{name}:", "          " + "".join(f"{c:>11}" for c in columns)]
    for label, row in zip(rows, matrix, strict=True):
        lines.append(f"  {label:<8}" + "".join(f"{v:11.5f}" for v in row))
    return "\n".join(lines)


def describe_truth_model(truth) -> str:
    trim = truth.trim
    lines = [
        f"{truth.aircraft} ({truth.airframe} airframe) trimmed at {truth.condition.label}, "
        f"JSBSim {truth.jsbsim_version}",
        f"  trim: Mach {trim.mach:.3f}, {trim.altitude_m:.1f} m, TAS {trim.true_airspeed_m_s:.1f} m/s, "
        f"alpha {np.degrees(trim.alpha_rad):.2f} deg, throttle {trim.throttle:.3f}, gear up",
        f"  states {', '.join(f'{s} [{u}]' for s, u in zip(truth.state_names, truth.state_units, strict=True))}; "
        f"inputs {', '.join(f'{i} [{u}]' for i, u in zip(truth.input_names, truth.input_units, strict=True))}",
        "",
        format_matrix("continuous A", truth.A_continuous, truth.state_names, truth.state_names),
        format_matrix("continuous B", truth.B_continuous, truth.state_names, truth.input_names),
        format_matrix(f"discrete A (zero-order hold, T = {truth.dt:g} s)", truth.A, truth.state_names,
                      truth.state_names),
        format_matrix("discrete B", truth.B, truth.state_names, truth.input_names),
        "",
        f"{truth.axis} modes:",
    ]
    lines += ["  " + mode.describe() for mode in truth.modes().values()]
    return "\n".join(lines)


def run_linearize(args: argparse.Namespace) -> int:
    from flightid.aircraft.finite_difference import check_linearisation

    truth = truth_model_from_args(args)
    print(describe_truth_model(truth))
    print(f"\n{check_linearisation(truth)}")
    if args.json:
        print(f"\nwrote {truth.save(args.json)}")
    return 0


def run_validate_model(args: argparse.Namespace) -> int:
    """``flightid validate --model``: a model's validation fit beside the trim model's and the ceilings."""
    from flightid.commands.fly import fit_table
    from flightid.evidence.plots import plot_prediction
    from flightid.evidence.predictions import model_fits, model_to_validate
    from flightid.files import write_text_atomic
    from flightid.testbed.parts import truth_for

    label, theta, scenario, structure, aircraft = model_to_validate(args.model, plant=args.plant, where="--model")
    truth = truth_for(scenario)
    out = out_folder(args)
    validation, fits = model_fits(scenario, {label: theta, "trim model": truth.theta}, structure=structure,
                                  aircraft=aircraft)
    flights = {g: [f.manoeuvre.label for f in validation.flights if f.manoeuvre.group == g]
               for g in validation.groups}
    print(f"{label} on {scenario.flight.plant}, {truth.condition.label}: validation fit, % (simulated in "
          f"{validation.segment_samples * validation.dt:g} s segments from the true state)")
    print("\n".join(fit_table(list(fits.items()), groups=validation.groups, states=validation.state_names,
                              flights=flights)))
    out.mkdir(parents=True, exist_ok=True)
    import json

    write_text_atomic(out / "validation_fit.json", json.dumps(
        {"model": label, "groups": list(validation.groups), "states": list(validation.state_names),
         "manoeuvres": flights, "fit_percent": {k: v.tolist() for k, v in fits.items()}}, indent=2) + "\n")
    figure = plot_prediction(validation, {"trim model": truth.theta, label: theta}, path=out / "prediction.png")
    print(f"\nwrote {out / 'validation_fit.json'} and {figure}")
    return 0


def validate_lists(args: argparse.Namespace) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(``--amplitudes-deg``, ``--excitation-scales``): comma-separated numbers (the older
    space-separated form read too), their defaults when not given; no scales for "none"."""
    amplitudes = (AXES[args.axis].doublet_amplitudes if args.amplitudes_deg is None
                  else tuple(comma_separated_numbers(args.amplitudes_deg, "--amplitudes-deg")))
    if not amplitudes:
        raise InputError("--amplitudes-deg: no amplitude given; expected comma-separated degrees, e.g. 1,5,15")
    if args.excitation_scales is None:
        scales = EXCITATION_SCALES
    elif comma_separated(args.excitation_scales) == ["none"]:
        scales = ()
    else:
        scales = tuple(comma_separated_numbers(args.excitation_scales, "--excitation-scales"))
    return amplitudes, scales


def run_validate(args: argparse.Namespace) -> int:
    if args.model is not None:
        return run_validate_model(args)
    from flightid.aircraft.validation import validate_truth_model
    from flightid.evidence.plots import plot_validation
    from flightid.evidence.validity import reachable_against_trim, validity_table, write_validity_csv
    from flightid.testbed.parts import flown_excitation

    amplitudes_deg, scales = validate_lists(args)
    truth = truth_model_from_args(args)
    out = out_folder(args)
    cases = validate_truth_model(truth, amplitudes_deg=amplitudes_deg, duration_s=args.duration)
    out.mkdir(parents=True, exist_ok=True)
    print(f"Truth model ({truth.condition.label}, {truth.airframe}) against nonlinear JSBSim, doublets from trim,")
    print(f"{args.duration:g} s each. Normalised RMS error (RMS of the difference / RMS of the JSBSim response):\n")
    print(f"  {'input':<8}{'amplitude':>10}" + "".join(f"{s:>9}" for s in truth.state_names) + "   agreement")
    for case in cases:
        worst = float(np.max(case.nrmse))
        verdict = "close" if worst < 0.1 else "fair" if worst < 0.3 else "linear model no longer holds"
        print(f"  {case.surface:<8}{case.amplitude_deg:>8g}°" + "".join(f"{v:9.3f}" for v in case.nrmse)
              + f"   {verdict}")
    figure = plot_validation(cases, state_names=truth.state_names, path=out / "validation.png")
    truth.save(out / "truth_model.json")
    if scales:
        scenario = truth_model_scenario(args, duration_s=args.flight_duration)
        peaks = scenario.axis.describe_values(flown_excitation(scenario, truth).amplitude_deg, digits=1)
        print(f"\nReachable model (noise-free fit of the flown trajectory) against the trim model: the default "
              f"closed loop on JSBSim,\n{args.flight_duration:g} s, excitation ({scenario.excitation.kind}, peaks "
              f"{peaks}) scaled; |reachable - trim| / |trim| of the sensitive "
              "parameters:\n")
        points = reachable_against_trim(scenario, truth=truth, scales=scales)
        print(validity_table(points))
        table = write_validity_csv(points, out / "reachable_vs_trim.csv")
        print(f"\nwrote {figure}, {table} and {out / 'truth_model.json'}")
    else:
        print(f"\nwrote {figure} and {out / 'truth_model.json'}")
    return 0


def add_parsers(subparsers) -> None:
    linearize = subparsers.add_parser(
        "linearize", help="trim the JSBSim aircraft, linearise, print the lateral model and its modes",
        description="Trim the JSBSim aircraft wings-level, linearise it, keep the lateral-directional block, "
        "discretise it (zero-order hold) and print the matrices and the lateral modes.")
    add_truth_model_options(linearize)
    linearize.add_argument("--json", type=Path, help="write the truth model to this JSON file")
    linearize.set_defaults(func=run_linearize)

    validate = subparsers.add_parser(
        "validate", help="fly doublets on nonlinear JSBSim and on the truth model, and compare",
        description="Fly aileron and rudder doublets of growing amplitude on the nonlinear JSBSim aircraft and on "
        "the linear truth model from trim, and report how well they agree per state and amplitude; then fly the "
        "default closed loop with growing excitation and report how far the reachable model moves from the trim "
        "model: the linear model's range of validity.")
    add_truth_model_options(validate)
    validate.add_argument("--amplitudes-deg", nargs="+", default=None, metavar="DEG,...",
                          help="doublet amplitudes, deg of surface deflection, comma-separated (default "
                               f"{','.join(f'{a:g}' for a in AXES['lateral'].doublet_amplitudes)}; longitudinal "
                               f"{','.join(f'{a:g}' for a in AXES['longitudinal'].doublet_amplitudes)})")
    validate.add_argument("--duration", type=float, default=10.0, metavar="SECONDS",
                          help="length of each case, s (default 10)")
    validate.add_argument("--excitation-scales", nargs="*", default=None, metavar="SCALE,...",
                          help="multiples (dimensionless) of the default scenario's excitation amplitude at which to "
                               "fly the closed loop and set its reachable model against the trim model, "
                               f"comma-separated (default {','.join(f'{a:g}' for a in EXCITATION_SCALES)}; none, "
                               "or the flag alone, to skip)")
    validate.add_argument("--flight-duration", type=float, default=60.0, metavar="SECONDS",
                          help="length of each of those closed-loop flights, s (default 60)")
    validate.add_argument("--model", type=Path, metavar="RUN_FOLDER_OR_JSON",
                          help="score this run's final model (a run folder) or this truth-model JSON on the "
                               "validation flights of its aircraft, beside the trim model and the best models of "
                               "its structure (instead of the doublets)")
    validate.add_argument("--plant", choices=("jsbsim", "linear"), default=None,
                          help="with --model: the plant the validation flights are flown on (default: the run's, "
                               "or jsbsim for a JSON)")
    add_out_option(validate, "validate")
    validate.set_defaults(func=run_validate)
