"""Options the commands share, spelled one way everywhere, and the scenario they make.

A value comes from the ``--config`` file unless a flag gives it; without ``--config``, from the
scenario's defaults (the paper's FC2 experiment on the JSBSim F-16). Option names carry their
unit where it is not SI (``--noise-std-deg``) or where the name alone would not say it
(``--altitude-m``); durations are in seconds, as their help says.

This module is light to import (no numba, SciPy or JSBSim): ``flightid --help`` and argument
errors answer at once, and each command imports the library when it runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import tomllib
from collections.abc import Sequence
from pathlib import Path

from flightid.control.base import resolve_law
from flightid.errors import InputError
from flightid.identification.registry import METHODS, UnknownMethodError, expected_methods, resolve_method
from flightid.testbed.faults import Faults
from flightid.testbed.scenario import EXCITATION_KINDS, PLANTS, Scenario, section_from_table

DEFAULTS = Scenario()


def add_flight_options(parser: argparse.ArgumentParser, *, config: bool = True,
                       duration_s: float = DEFAULTS.flight.duration_s) -> None:
    """Which scenario to fly: its file, the plant, the aircraft and its airframe, the flight condition,
    the run's length and noise (``duration_s``: the command's own default length, when it is not the
    scenario's)."""
    flight = DEFAULTS.flight
    group = parser.add_argument_group("scenario (a flag overrides the --config file; without one, the defaults)")
    if config:
        group.add_argument("--config", type=Path, metavar="TOML",
                           help="scenario file (a run folder's config.toml re-runs it)")
    group.add_argument("--plant", choices=PLANTS,
                       help=f"jsbsim: the nonlinear F-16; linear: the truth model itself (default {flight.plant})")
    add_aircraft_options(group, keep_scenario=True)
    group.add_argument("--mach", type=float,
                       help="trim Mach number (default: the aircraft's own; FC2's 0.9 for the f16)")
    group.add_argument("--altitude-m", type=float,
                       help="trim altitude, m (default: the aircraft's own; FC2's 3000 for the f16)")
    group.add_argument("--duration", type=float, metavar="SECONDS",
                       help=f"simulated time, s (default {duration_s:g})")
    group.add_argument("--seed", type=int, help=f"measurement-noise seed (default {flight.seed})")
    group.add_argument("--noise-scale", type=float,
                       help="multiply the noise standard deviations "
                            f"({', '.join(f'{s:g}' for s in DEFAULTS.noise.std)} deg/s, deg/s, deg, deg on the lateral "
                            "axis; default 1)")
    group.add_argument("--excitation", choices=EXCITATION_KINDS,
                       help=f"designed input for identification (default {DEFAULTS.excitation.kind}; "
                            "none: the paper's inputs only)")
    group.add_argument("--controller", metavar="LAW",
                       help=f"control law: {DEFAULTS.controller.law} (default), an installed entry point or "
                            "module:Class; flightid estimators lists them")
    group.add_argument("--fault", action="append", default=[], metavar="KEY=VALUE",
                       help="[faults] settings, comma-separated or repeated, e.g. outlier_rate=0.02 or "
                            "aileron_effectiveness=0.5,aileron_loss_time_s=30 (rates per sample, times in s, angles "
                            "in deg; every key: docs/configuration.md)")


def add_aircraft_options(group, *, keep_scenario: bool) -> None:
    """Add ``--aircraft`` (a model of the jsbsim wheel, :func:`~flightid.aircraft.catalogue.wheel_aircraft`:
    :func:`scenario_from_args` and the truth model's factory refuse another) and ``--airframe``
    to ``group``, a parser or an argument group.

    With ``keep_scenario`` an option not given is None, so that the ``--config`` scenario's value
    stands; without, it is the default scenario's.
    """
    from flightid.aircraft.jsbsim_model import AIRFRAMES  # (JSBSim itself: light)
    from flightid.axes import AXES

    flight = DEFAULTS.flight
    # Not argparse's choices: an unknown aircraft is one line, the one the truth model's factory says.
    group.add_argument("--aircraft", default=None if keep_scenario else flight.aircraft,
                       help="a JSBSim model of the jsbsim wheel: f16, 737, c172p, ... (docs/aircraft.md; "
                            f"default {flight.aircraft}); its flight condition is its own unless --mach or "
                            "--altitude-m say otherwise")
    group.add_argument("--airframe", choices=AIRFRAMES, default=None if keep_scenario else flight.airframe,
                       help="bare: the surfaces follow the commands; augmented: as shipped, with its stability loops "
                            f"(default {flight.airframe}); the truth model is the airframe's")
    group.add_argument("--axis", choices=tuple(AXES), default=None if keep_scenario else flight.axis,
                       help="lateral: p, r, beta, phi from aileron and rudder; longitudinal: V, alpha, q, theta from "
                            f"the elevator, the other axis held at trim inside JSBSim (default {flight.axis})")


def add_estimator_option(parser: argparse.ArgumentParser, *, default: Sequence[str], several: bool,
                         allowed: Sequence[str] | None = None, default_text: str | None = None) -> None:
    """``--estimator``: one method, or (``several``) a list, comma-separated or repeated. Any name the
    registry resolves is taken (a built-in, a variant, an entry point, module:Class); ``allowed``
    only says which the help names first (default: the built-ins); ``default_text`` says the default
    in the help where it is not simply ``default``."""
    what = "methods, comma-separated or repeated" if several else "method"
    named = ", ".join(allowed if allowed is not None else METHODS)
    parser.add_argument("--estimator", action="append", default=[], metavar="METHOD",
                        help=f"identifier {what}: {named}, a variant (mv_paper, ...), an installed entry point or "
                             f"module:Class; flightid estimators lists them "
                             f"(default {default_text or ','.join(default)})")
    parser.set_defaults(estimator_default=tuple(default), estimator_several=several)


def add_out_option(parser: argparse.ArgumentParser, command: str) -> None:
    parser.add_argument("--out", type=Path, metavar="FOLDER",
                        help=f"output folder (default runs/{command}-<date>-<time>)")
    parser.set_defaults(out_command=command)


def add_parallel_options(parser) -> None:
    """``--workers`` and ``--dask``: where a command's runs are flown."""
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="fly the runs on the Dask scheduler at ADDRESS (e.g. tcp://host:8786), or 'local' "
                             "for a LocalCluster of --workers processes; the table is the same either way")


def workers(args: argparse.Namespace) -> int:
    """``--workers``, checked."""
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected an integer >= 1")
    return args.workers


def estimators(args: argparse.Namespace) -> list[str]:
    """The methods ``--estimator`` names (each resolved by the registry), or the command's default."""
    names = comma_separated(args.estimator)
    names = names or list(args.estimator_default)
    unknown = []
    for name in names:
        try:
            resolve_method(name)
        except UnknownMethodError:
            unknown.append(name)
        except InputError as error:
            raise InputError(f"--estimator {name}: {error}") from None
    if unknown:
        raise InputError(f"--estimator: unknown {', '.join(unknown)}; expected {expected_methods()}")
    if not args.estimator_several and len(names) > 1:
        raise InputError(f"--estimator: one method here, got {','.join(names)} (flightid compare flies several)")
    return names


def comma_separated(values: Sequence[str] | str | None) -> list[str]:
    """The items of a list option: each value split at commas, blanks dropped (a repeated flag's
    values, or the words of the older space-separated form, one after the other)."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [item.strip() for value in values for item in value.split(",") if item.strip()]


def comma_separated_numbers(values: Sequence[str] | str | None, option: str) -> list[float]:
    """The numbers of a list option (:func:`comma_separated`); an :class:`InputError` naming ``option``."""
    items = comma_separated(values)
    try:
        return [float(item) for item in items]
    except ValueError:
        shown = values if isinstance(values, str) else " ".join(values or ())
        raise InputError(f"{option} {shown!r}: expected comma-separated numbers, e.g. 1,5,15") from None


def out_folder(args: argparse.Namespace) -> Path:
    """``--out``, or a new timestamped folder under runs/. Nothing is overwritten: a path that is a
    file, or a folder that holds anything (unless ``--resume`` continues it), is refused, and a
    default name already taken gets a number."""
    if args.out is None:
        stem = Path("runs") / f"{args.out_command}-{time.strftime('%Y%m%d-%H%M%S')}"
        out, number = stem, 1
        while out.exists():
            number += 1
            out = stem.with_name(f"{stem.name}-{number}")
        return out
    out = args.out
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; expected a new or empty folder")
    if out.is_dir() and any(out.iterdir()) and not getattr(args, "resume", False):
        raise InputError(f"--out {out}: the folder holds files already; expected a new or empty folder"
                         + (" (or --resume to continue it)" if hasattr(args, "resume") else ""))
    return out


def check_aircraft_option(aircraft: str | None) -> None:
    """Refuse an ``--aircraft`` the jsbsim wheel does not ship, in one line naming the option."""
    from flightid.aircraft.catalogue import check_aircraft_name  # (JSBSim itself: light)

    if aircraft is not None:
        try:
            check_aircraft_name(aircraft)
        except InputError as error:
            raise InputError(f"--aircraft: {error}") from None


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The ``--config`` scenario (or the default one) with the flags given on top of it."""
    scenario = Scenario.load(args.config) if getattr(args, "config", None) else Scenario()
    check_aircraft_option(args.aircraft)
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration {args.duration}: expected a number of seconds > 0")
    flight = {key: value for key, value in (("plant", args.plant), ("duration_s", args.duration),
                                            ("seed", args.seed), ("mach", args.mach),
                                            ("altitude_m", args.altitude_m), ("aircraft", args.aircraft),
                                            ("airframe", args.airframe), ("axis", args.axis)) if value is not None}
    sections: dict[str, dict] = {"flight": flight}
    if args.noise_scale is not None:
        sections["noise"] = {"scale": args.noise_scale}
    if args.excitation is not None:
        sections["excitation"] = {"kind": args.excitation}
    if getattr(args, "estimator_several", True) is False and args.estimator:
        sections["estimator"] = {"method": estimators(args)[0], "options": {}}
    if getattr(args, "controller", None):
        try:
            resolve_law(args.controller)
        except InputError as error:
            raise InputError(f"--controller: {error}") from None
        if args.controller != scenario.controller.law:
            sections["controller"] = {"law": args.controller, "options": {}}
    telemetry = {}
    if getattr(args, "mavlink", None) is not None:
        telemetry["mavlink"] = args.mavlink
        telemetry["realtime"] = 1.0 if args.realtime is None else args.realtime
    elif getattr(args, "realtime", None) is not None:
        telemetry["realtime"] = args.realtime
    if getattr(args, "tlog", None):
        telemetry["tlog"] = str(args.tlog)
    sections["telemetry"] = telemetry
    scenario = scenario.replace(**sections)
    return with_faults(scenario, args.fault) if args.fault else scenario


def with_faults(scenario: Scenario, settings: list[str]) -> Scenario:
    """``--fault KEY=VALUE`` settings (comma-separated or repeated) on top of the scenario's [faults]
    table (TOML values)."""
    table = dataclasses.asdict(scenario.faults)
    for setting in comma_separated(settings):
        key, equals, text = setting.partition("=")
        if not equals or not key:
            raise InputError(f"--fault {setting}: expected KEY=VALUE, e.g. outlier_rate=0.02")
        try:
            table[key] = tomllib.loads(f"value = {text}")["value"]
        except tomllib.TOMLDecodeError:
            table[key] = text                       # a bare word, such as a state name
    faults = section_from_table(Faults, table, "--fault")
    return dataclasses.replace(scenario, faults=faults)


def add_truth_model_options(parser: argparse.ArgumentParser) -> None:
    """Which truth model to build (linearize, validate, study)."""
    group = parser.add_argument_group("truth model")
    add_aircraft_options(group, keep_scenario=False)
    group.add_argument("--mach", type=float,
                       help="trim Mach number (default: the aircraft's own; FC2's 0.9 for the f16)")
    group.add_argument("--altitude-m", type=float,
                       help="trim altitude, m (default: the aircraft's own; FC2's 3000 for the f16)")
    group.add_argument("--dt", type=float, default=DEFAULTS.timing.dt_s,
                       help=f"sample time of the discrete model, s (default {DEFAULTS.timing.dt_s:g})")


def truth_model_from_args(args: argparse.Namespace):
    """The truth model the truth-model options name (the one factory, :func:`build_truth_model`)."""
    from flightid.aircraft.catalogue import condition_for
    from flightid.aircraft.truth_model import build_truth_model  # (JSBSim and SciPy: imported to run)

    check_aircraft_option(args.aircraft)
    condition = condition_for(args.aircraft, mach=args.mach, altitude_m=args.altitude_m)
    return build_truth_model(condition=condition, aircraft=args.aircraft, airframe=args.airframe, dt=args.dt,
                             axis=args.axis)


def truth_model_scenario(args: argparse.Namespace, **flight) -> Scenario:
    """The default scenario at the truth-model options' condition, aircraft and sample time
    (``flight``: other keys of its [flight] table)."""
    return Scenario().replace(flight={"mach": args.mach, "altitude_m": args.altitude_m, "aircraft": args.aircraft,
                                      "airframe": args.airframe, "axis": args.axis, **flight},
                              timing={"dt_s": args.dt})


class ProgressBar:
    """A progress bar on standard error when it is a terminal, drawn from its first update: an
    error found before the work starts still prints as one line, and a log file gets no bar.
    ``bar.to(done)`` moves it, ``bar.close()`` ends it."""

    def __init__(self, *, total: float, desc: str, unit: str, bar_format: str | None = None) -> None:
        self._options = {"total": total, "desc": desc, "unit": unit, "leave": False, "bar_format": bar_format,
                         "disable": None}
        self._bar = None

    def to(self, done: float) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(**self._options)
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
