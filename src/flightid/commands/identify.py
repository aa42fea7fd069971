"""``flightid identify``: :func:`flightid.identification.recorded.identify` on a file, a run's
history.csv first (what it reads and assumes: :data:`DESCRIPTION`, the help text)."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flightid.commands.options import add_estimator_option, estimators
from flightid.errors import InputError
from flightid.files import read_text, write_text_atomic
from flightid.identification.registry import METHODS, estimator_class, make_estimator
from flightid.testbed.scenario import DEFAULT_NOISE_STD_DEG

DESCRIPTION = """\
Identify the unknown rows of [A B] from recorded states and inputs.

A run's history.csv (flightid fly or compare) needs no options: its columns time_s,
measured_<state> and input_<input> are read, and the config.toml beside it gives the method and
its options, the noise, the unknown rows, the known ones and the start (its start model), and
the schedule; an option overrides each. Pairs the run's identifier refused are skipped.

Another CSV has a header row, a time column (time_s or time) and a column per state and input
(--states, --inputs; the prefixes measured_ and input_ are optional), says its units (--units;
without it rad, and magnitudes that say degrees are refused), and holds in row k y(k) and the
input of the pair from k (--input-row). Its known rows and start: --theta0-json, else the FC2
truth model. Times are used: T is inferred (or --dt), a pair with an end missing from the file
is skipped, and irregular, repeated or decreasing times are errors. A run flown with MV is not
reproduced: its loop gave MV the feedback's input-noise cross-covariance, which no file holds.
"""

#: Prefixes of history.csv's columns of the measured states and of the identifier's inputs.
STATE_PREFIX, INPUT_PREFIX = "measured_", "input_"
TIME_COLUMNS = ("time_s", "time")
#: States that are rates (rad/s); the other states and the inputs are angles (rad).
RATE_STATES = ("p", "q", "r")
#: Magnitudes no lateral record in rad/s and rad reaches, and one in degrees soon does.
RATE_LIMIT_RAD_S, ANGLE_LIMIT_RAD = 10.0, 3.2
DEFAULT_STATES, DEFAULT_INPUTS, DEFAULT_ROWS, DEFAULT_METHOD = "p,r,beta,phi", "aileron,rudder", "1,3", "mv"


def add_parsers(subparsers) -> None:
    parser = subparsers.add_parser("identify", help="identify [A B] from recorded data (a run's history.csv, a CSV)",
                                   description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--csv", required=True, help="a run folder's history.csv, or another CSV with a header row")
    data = parser.add_argument_group("columns and units (another CSV)")
    data.add_argument("--time", help="the time column, s (default time_s, else time)")
    data.add_argument("--states", default=DEFAULT_STATES,
                      help=f"the states, each read from column measured_NAME or NAME (default {DEFAULT_STATES})")
    data.add_argument("--inputs", default=DEFAULT_INPUTS,
                      help=f"the inputs, each read from column input_NAME or NAME (default {DEFAULT_INPUTS})")
    data.add_argument("--input-row", choices=("start", "end"),
                      help="whose input a row holds: start, the pair from that row (a CSV's default); end, the pair "
                           "ending at it (history.csv's input_ columns)")
    data.add_argument("--units", choices=("rad", "deg"),
                      help="of the states and inputs: rad (rad/s for rates; history.csv's) or deg (deg/s); "
                           "without it rad, and magnitudes that say degrees are refused")
    data.add_argument("--dt", type=float, metavar="SECONDS",
                      help="the sample time (default: a run's timing.dt_s, else inferred from the time column)")
    method = parser.add_argument_group("identification (default: the run's config.toml, else as stated)")
    add_estimator_option(method, allowed=METHODS, default=(DEFAULT_METHOD,), several=False,
                         default_text=f"the run's, else {DEFAULT_METHOD}")
    noise = ",".join(f"{s:g}" for s in DEFAULT_NOISE_STD_DEG)
    method.add_argument("--noise-std-deg", help="measurement-noise sigma per state, deg/s for rates and deg for "
                                                f"angles, comma separated (default: the run's, else {noise})")
    method.add_argument("--ell", type=int, help="identify every ell-th pair (default: a run's identification_every "
                                                "for the methods that thin pairs, else the method's own)")
    method.add_argument("--unknown-rows", help=f"1-based rows of [A B] to identify (default: the run's, else "
                                               f"{DEFAULT_ROWS})")
    method.add_argument("--theta0-json", help="the start and the known rows: a truth-model JSON (flightid linearize "
                                              "--json) or a JSON list of rows (default: the run's start model, else "
                                              "the FC2 truth model)")
    parser.add_argument("--out", type=Path, metavar="FOLDER", help="write estimates.json and estimates.png into this "
                                                                   "new (or empty) folder")
    parser.set_defaults(func=run)


# --------------------------------------------------------------------- reading the file
@dataclass(frozen=True)
class Table:
    """A CSV's header and cells, each data row with its line number."""

    path: str
    header: list[str]
    cells: list[list[str]]
    lines: list[int]

    @classmethod
    def read(cls, path: str) -> Table:
        cells, lines = [], []
        with io.StringIO(read_text(path, what="CSV"), newline="") as handle:
            reader = csv.reader(handle)
            try:
                header = next(reader, None)
                for row in reader:
                    if row:
                        cells.append(row)
                        lines.append(reader.line_num)
            except csv.Error as error:
                raise InputError(f"{path}, line {reader.line_num}: not CSV ({error})") from None
        if header is None:
            raise InputError(f"{path}: empty file; expected a header row naming the columns")
        if len(cells) < 2:
            raise InputError(f"{path}: {len(cells)} data row(s); expected at least 2")
        return cls(str(path), [h.strip() for h in header], cells, lines)

    @property
    def is_history(self) -> bool:
        """Whether the columns are flightid's history.csv's (docs/run_folder.md)."""
        return {"time_s", "identified"} <= set(self.header) and any(c.startswith(STATE_PREFIX) for c in self.header)

    def numbers(self, column: str) -> np.ndarray:
        """The column as floats; an empty cell is a missing value (NaN)."""
        index, values = self.header.index(column), np.empty(len(self.cells))
        for r, row in enumerate(self.cells):
            if len(row) != len(self.header):
                raise InputError(f"{self.path}, line {self.lines[r]}: {len(row)} cells; expected {len(self.header)}, "
                                 "as the header")
            cell = row[index].strip()
            try:
                values[r] = float(cell) if cell else math.nan
            except ValueError:
                raise InputError(f"{self.path}, line {self.lines[r]}, column {column!r}: {cell!r} is not a number "
                                 "(expected a number, or nan for a missing sample).") from None
        return values

    def columns_of(self, names: list[str], prefix: str, what: str) -> list[str]:
        """The column of each name: ``prefix + name`` (history.csv's) if the header has it, else the name."""
        found = [next((c for c in (prefix + name, name) if c in self.header), None) for name in names]
        missing = [name for name, column in zip(names, found, strict=True) if column is None]
        if missing:
            raise InputError(f"{self.path}, line 1: missing column(s) {missing} for the {what} ({prefix}NAME or "
                             f"NAME); the header has {self.header}")
        return found


@dataclass(frozen=True)
class Recording:
    """The file's states y (rows, n) and inputs u (rows - 1, m: of the pair from each row) in SI
    units, and each row's time and place on the sample grid (``sample``, T = ``dt``)."""

    table: Table
    states: list[str]
    inputs: list[str]
    y: np.ndarray
    u: np.ndarray
    times: np.ndarray
    sample: np.ndarray
    dt: float
    units: str
    first_sample: int        # the first row's k counted from t = 0 (a run's)


def read_recording(args, table: Table, *, run_dt: float | None) -> Recording:
    """The states, inputs and times of ``table``, checked; ``run_dt``: a run folder's T."""
    from flightid.identification.recorded import sample_numbers

    states = [s.strip().removeprefix(STATE_PREFIX) for s in args.states.split(",") if s.strip()]
    inputs = [s.strip().removeprefix(INPUT_PREFIX) for s in args.inputs.split(",") if s.strip()]
    time = args.time or next((c for c in TIME_COLUMNS if c in table.header), None)
    if time not in table.header:
        raise InputError(f"{table.path}, line 1: no time column {time or ' or '.join(TIME_COLUMNS)!r}; give --time "
                         f"NAME (the header has {table.header})")
    state_columns = table.columns_of(states, STATE_PREFIX, "states")
    input_columns = table.columns_of(inputs, INPUT_PREFIX, "inputs")
    if table.is_history and args.units == "deg":
        raise InputError(f"--units deg: {table.path} is flightid's history.csv, which is in rad and rad/s")
    scale = math.radians(1.0) if args.units == "deg" else 1.0
    values = np.column_stack([table.numbers(c) for c in state_columns + input_columns]) * scale
    if args.units is None and not table.is_history:
        check_magnitudes(table, values, columns=state_columns + input_columns, states=states)
    by_row = values[:, len(states):]
    input_row = args.input_row or ("end" if table.is_history else "start")
    times = table.numbers(time)
    try:
        sample, dt = sample_numbers(times, sample_time=args.dt or run_dt, row_label=lambda i: f"line {table.lines[i]}")
    except InputError as error:
        raise InputError(f"{table.path}, {error}") from None
    return Recording(table=table, states=states, inputs=inputs, y=values[:, :len(states)],
                     u=by_row[1:] if input_row == "end" else by_row[:-1], times=times, sample=sample, dt=dt,
                     units="rad" if table.is_history else args.units or "rad", first_sample=round(times[0] / dt))


def check_magnitudes(table: Table, values: np.ndarray, *, columns: list[str], states: list[str]) -> None:
    """Refuse the largest value beyond what a record in rad/s and rad holds (a file in degrees)."""
    limits = np.array([RATE_LIMIT_RAD_S if s in RATE_STATES else ANGLE_LIMIT_RAD for s in states]
                      + [ANGLE_LIMIT_RAD] * (len(columns) - len(states)))
    excess = np.abs(np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0)) - limits
    row, column = np.unravel_index(np.argmax(excess), values.shape)
    if excess[row, column] > 0:
        unit = "rad/s" if limits[column] == RATE_LIMIT_RAD_S else "rad"
        raise InputError(f"{table.path}, line {table.lines[row]}, column {columns[column]!r}: "
                         f"{values[row, column]:.6g} is implausible in {unit} (above {limits[column]:g}); if the file "
                         "is in degrees give --units deg, or --units rad to take it as it is")


def read_theta0(path: str, n: int, m: int, *, dt: float | None = None) -> np.ndarray:
    """[A B] (n, n+m) from a truth-model JSON file (discretised at ``dt`` when given) or a JSON list of rows."""
    from flightid.aircraft.truth_model import TruthModel

    try:
        data = json.loads(read_text(path, what="initial [A B]"))
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: line {error.lineno}: not valid JSON ({error.msg})") from None
    if isinstance(data, dict):
        model = TruthModel.from_dict(data, source=path)
        if dt is not None and not math.isclose(model.dt, dt, rel_tol=1e-6):
            raise InputError(f"{path}: its model is discretised at T = {model.dt:g} s; the data sample every {dt:g} s")
        theta0 = model.theta
    else:
        try:
            theta0 = np.array(data, dtype=float)
        except (ValueError, TypeError):
            raise InputError(f"{path}: expected a truth-model JSON or a list of {n} rows of {n + m} numbers") from None
    if theta0.shape != (n, n + m):
        raise InputError(f"{path}: [A B] has shape {theta0.shape}. Expected ({n}, {n + m}).")
    return theta0


def _floats(text: str, what: str, count: int | None = None) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(f"--{what} {text!r}: expected comma-separated numbers.") from None
    if count is not None and values.size != count:
        raise InputError(f"--{what} has {values.size} values. Expected {count}.")
    return values


# --------------------------------------------------------------------- what to identify, and from where
@dataclass(frozen=True)
class RunFolder:
    """The run folder a history.csv is in: its scenario (config.toml) and its summary's counts."""

    config: Path
    scenario: Any
    counts: dict

    @classmethod
    def of(cls, table: Table) -> RunFolder | None:
        config = Path(table.path).parent / "config.toml"
        if not (table.is_history and config.is_file()):
            return None
        from flightid.testbed.scenario import Scenario

        try:
            counts = dict(json.loads((config.parent / "summary.json").read_text())["counts"])
        except (OSError, ValueError, KeyError, TypeError):        # no summary yet, or one of a run still going
            counts = {}
        return cls(config=config, scenario=Scenario.load(config), counts=counts)

    def ell(self, method: str | None = None, options: dict | None = None) -> int:
        """ell of ``method`` as the run's loop schedules it; default the run's own."""
        from flightid.testbed.parts import identification_period

        ell = identification_period(self.scenario, method=method, options=options)
        return estimator_class(method or self.scenario.estimator.method).default_ell if ell is None else ell

    def refused(self, recording: Recording) -> np.ndarray:
        """pair_valid (rows - 1,): False where the run's own identifier was due to absorb a pair of
        finite values and did not (its monitor had rejected or screened out a sample)."""
        identified = recording.table.numbers("identified")[1:] > 0
        ends = (recording.sample + recording.first_sample)[1:]
        finite = np.all(np.isfinite(np.hstack([recording.y[:-1], recording.u, recording.y[1:]])), axis=1)
        due = (np.diff(recording.sample) == 1) & finite & (ends % self.ell() == 0)
        return ~(due & ~identified)


@dataclass(frozen=True)
class Setup:
    """What :func:`identify` is given (``arguments``: method, options, noise, structure, start) and
    what to say of it: the options, else the run's config.toml, else the defaults."""

    arguments: dict
    known_from: str
    start: str


def setup(args, recording: Recording, run: RunFolder | None) -> Setup:
    """What to identify, and from where (:class:`Setup`)."""
    from flightid.identification.structure import ParameterStructure
    from flightid.testbed.parts import initial_estimate, start_model

    n, m = len(recording.states), len(recording.inputs)
    scenario = run.scenario if run else None
    method = estimators(args)[0] if args.estimator else scenario.estimator.method if run else DEFAULT_METHOD
    options = dict(scenario.estimator.options) if run and method == scenario.estimator.method else {}
    if run:
        options["ell"] = run.ell(method, options)
    if args.ell is not None:
        options["ell"] = args.ell
    if args.noise_std_deg is None and not run and n != len(DEFAULT_NOISE_STD_DEG):
        raise InputError(f"--noise-std-deg: the data have {n} states; give their {n} noise levels")
    noise_std = (np.radians(_floats(args.noise_std_deg, "noise-std-deg", n)) if args.noise_std_deg is not None
                 else np.asarray(scenario.noise_model_std_si) if run else np.radians(DEFAULT_NOISE_STD_DEG))
    truth = None
    if args.theta0_json:
        theta, known_from = read_theta0(args.theta0_json, n, m, dt=recording.dt), f"--theta0-json {args.theta0_json}"
    elif run:
        truth = checked_truth(run, recording)
        theta, start = start_model(scenario, truth), scenario.estimator.start
        known_from = f"{run.config}: its start model ({'the trim model' if start == 'trim' else start})"
    else:
        truth = checked_truth(run, recording)
        theta, known_from = truth.theta, (f"the truth model of the default flight condition ({truth.condition.label}, "
                                          f"{truth.aircraft} {truth.airframe}, T = {truth.dt:g} s)")
    # The run's rows as identified_structure takes them (its states are the data's: checked_truth).
    rows = ([recording.states.index(r) for r in scenario.estimator.rows if r in recording.states]
            if run and args.unknown_rows is None else _floats(args.unknown_rows or DEFAULT_ROWS, "unknown-rows") - 1)
    rows = [int(r) for r in rows]
    if not rows or any(not 0 <= r < n for r in rows):
        raise InputError(f"--unknown-rows {args.unknown_rows!r}: expected rows in 1..{n}.")
    structure = ParameterStructure.rows_unknown(theta, rows, state_names=recording.states, input_names=recording.inputs)
    if method not in METHODS:                     # a named variant may scale its options with the start model
        options["start_theta"] = theta
    estimator = make_estimator(method, structure=structure, noise_std=noise_std, **options)
    if run and truth is not None:
        initial = initial_estimate(scenario, truth, structure, estimator)
        q0, P0 = initial.q, initial.P
        settings = scenario.estimator
        start = f"{settings.initial_fraction:g} x the start model's unknowns, " + (
            "uninformed (the method's default covariance)" if settings.prior_relative_std == 0 else
            f"a prior of {settings.prior_relative_std:g} x each value as standard deviation")
    else:
        q0, P0 = structure.unknowns(theta), None
        start = "the unknowns at that model's values, the method's default covariance"
    # A run's loop identifies at the samples k = ell, 2 ell, ...: its pairs start at ell - 1.
    first_pair = (estimator.ell - 1 - recording.first_sample) % estimator.ell if run else 0
    arguments = {"structure": structure, "method": method, "noise_std": noise_std, "q0": q0, "P0": P0,
                 "first_pair": first_pair, **options}
    return Setup(arguments=arguments, known_from=known_from, start=start)


def checked_truth(run: RunFolder | None, recording: Recording):
    """The run's truth model, or the default flight condition's at the data's sample time, on the data's names."""
    from flightid.aircraft.truth_model import build_truth_model
    from flightid.testbed.parts import truth_for

    truth = truth_for(run.scenario) if run else build_truth_model(dt=recording.dt)
    if (tuple(recording.states), tuple(recording.inputs)) != (truth.state_names, truth.input_names):
        raise InputError(f"--states {','.join(recording.states)} --inputs {','.join(recording.inputs)}: the known rows "
                         f"would be the truth model's, whose states are {','.join(truth.state_names)} and inputs "
                         f"{','.join(truth.input_names)}; name them so (in that order) or give --theta0-json")
    return truth


# --------------------------------------------------------------------- the command
def run(args) -> int:
    from flightid.identification.recorded import equation_error_bound, identify

    if args.out is not None and (args.out.is_file() or (args.out.is_dir() and any(args.out.iterdir()))):
        raise InputError(f"--out {args.out}: {'is a file' if args.out.is_file() else 'is not empty'}; expected a new "
                         "or empty folder")
    table = Table.read(args.csv)
    folder = RunFolder.of(table)
    recording = read_recording(args, table, run_dt=folder.scenario.timing.dt_s if folder else None)
    chosen = setup(args, recording, folder)
    try:
        result = identify(recording.y, recording.u, sample_times=recording.times, sample_time=recording.dt,
                          pair_valid=folder.refused(recording) if folder else None, **chosen.arguments)
    except InputError as error:
        raise InputError(f"{table.path}: {error}") from None
    true_columns = [f"true_{s}" for s in recording.states]
    bound = None
    if set(true_columns) <= set(table.header):
        scale = math.radians(1.0) if recording.units == "deg" else 1.0
        x = np.column_stack([table.numbers(c) for c in true_columns]) * scale
        bound = equation_error_bound(result, x, recording.u, noise_std=chosen.arguments["noise_std"])
    final = ([table.numbers(name)[-1] for name in result.names] if folder and set(result.names) <= set(table.header)
             else None)
    report = Report(result=result, recording=recording, setup=chosen, folder=folder, bound=bound,
                    run_final=None if final is None else np.array(final))
    print(report.text())
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.out / "estimates.json", json.dumps(report.as_dict(), indent=2) + "\n")
        plot_estimates(result, path=args.out / "estimates.png", bound=bound)
        print(f"wrote {args.out}/: estimates.json, estimates.png")
    return 0


@dataclass(frozen=True)
class Report:
    """What the command prints and writes (``bound``: the reachable model and the bound, or None)."""

    result: Any
    recording: Recording
    setup: Setup
    folder: RunFolder | None
    bound: tuple[np.ndarray, np.ndarray] | None
    run_final: np.ndarray | None         # the run's own final estimates: history.csv's last row

    def text(self) -> str:
        result, recording, structure = self.result, self.recording, self.result.estimate.structure
        lines = [result.pairs_text(refused="the run's own identifier refused (its monitor had rejected a sample)")]
        what = (f"the history.csv of the run in {self.folder.config.parent}" if self.folder else
                "flightid's history.csv, without a config.toml beside it" if recording.table.is_history else "a CSV")
        known = ", ".join(s for i, s in enumerate(recording.states) if not structure.mask[i].any())
        lines += [f"data: {recording.table.path}, {what}; units {recording.units}",
                  "noise sigma: " + ", ".join(f"{s:.4g}" for s in np.degrees(self.setup.arguments["noise_std"]))
                  + " (deg/s for rates, deg)",
                  f"known rows ({known or 'none'}) from {self.setup.known_from}",
                  f"start: {self.setup.start}", f"options {dict(result.options)}", result.matrices_text()]
        final = self.run_final
        with np.errstate(divide="ignore", invalid="ignore"):
            difference = None if final is None else np.abs(result.estimate.q - final) / np.abs(final)
        if difference is not None and np.isfinite(difference).any():
            worst = int(np.nanargmax(np.where(np.isfinite(difference), difference, np.nan)))
            lines.append(f"the run's own final estimates (history.csv's last row, as written): largest "
                         f"relative difference {difference[worst]:.2g} ({result.names[worst]})")
        return "\n".join(lines + self.notes())

    def notes(self) -> list[str]:
        options, notes = self.result.options, []
        if options.get("closed_loop_correction") and options.get("bias_reduction"):
            notes.append("note: in a closed loop MV is also given the input-noise cross-covariance E{u(k) eta(k)^T} of "
                         "its feedback (docs/closed_loop_bias.md); recorded data do not carry it, so the correction "
                         "here is the open-loop one, and a closed-loop run's own MV estimates are not reproduced")
        counts = self.folder.counts if self.folder else {}
        changes, resets = counts.get("change_detections", 0), counts.get("estimator_resets", 0)
        if changes or resets:
            notes.append(f"note: the run's loop widened P after {changes} detected change(s) and reset its estimator "
                         f"{resets} time(s); neither is repeated here")
        refused = counts.get("rejected_measurements", 0) + counts.get("stuck_detections", 0)
        if refused and options["ell"] % self.folder.ell():
            notes.append(f"note: the run's monitor refused {refused} sample(s); history.csv marks only the pairs its "
                         f"own schedule (every {self.folder.ell()}) missed, so other pairs holding one are used here")
        return notes

    def as_dict(self) -> dict:
        result = self.result

        def finite_or_none(values):
            return [float(v) if math.isfinite(v) else None for v in values]

        pairs = {"scheduled": len(result.sample_index), "absorbed": result.estimate.updates,
                 "skipped_missing_value": result.pairs_missing_values, "skipped_across_gaps": result.pairs_across_gaps,
                 "skipped_refused": result.pairs_refused}
        data = {"source": self.recording.table.path, "method": result.method, "options": dict(result.options),
                "units": self.recording.units, "sample_time_s": self.recording.dt, "pairs": pairs,
                "known_rows_from": self.setup.known_from, "start": self.setup.start, "names": list(result.names),
                "values": result.estimate.q.tolist(), "std": finite_or_none(result.std), "theta": result.theta.tolist()}
        if self.bound is not None:
            data["reachable"], data["equation_error_bound_std"] = (finite_or_none(v) for v in self.bound)
        if self.run_final is not None:
            data["run_final"] = self.run_final.tolist()
        return data


def plot_estimates(result, *, path: Path, bound) -> Path:
    """Each estimate against time with +-2 sigma from the estimator's own P; the reachable model
    (dotted) and +-2 of the bound at the end (grey) when the file has the true states."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flightid.evidence.plots import robust_limits

    names, t, rows = result.names, result.end_times, -(-len(result.names) // 4)
    figure, axes = plt.subplots(rows, 4, figsize=(13.6, 2.3 * rows), sharex=True, squeeze=False)
    for index, (name, axis) in enumerate(zip(names, axes.flat, strict=False)):
        value, std = result.history[:, index], result.history_std[:, index]
        axis.plot(t, value, lw=1.0, color="C0", label=result.method)
        axis.fill_between(t, value - 2 * std, value + 2 * std, color="C0", alpha=0.15, lw=0, label="+-2 sigma")
        keep = [value[-1]]
        if bound is not None and math.isfinite(bound[0][index]):
            reachable, width = bound[0][index], 2 * bound[1][index]
            axis.axhline(reachable, color="0.3", ls=":", lw=1.0, label="reachable")
            if math.isfinite(width):
                axis.fill_between([t[int(0.8 * len(t))], t[-1]], reachable - width, reachable + width, color="0.5",
                                  alpha=0.35, lw=0, label="+-2 bound")
                keep += [reachable - width, reachable + width]
        axis.set_ylim(*robust_limits([value[len(value) // 10:]], keep=keep))
        axis.set_title(name, fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names):]:
        axis.set_visible(False)
    figure.supxlabel("time (s)", fontsize=8)
    axes.flat[0].legend(fontsize=6)
    figure.suptitle("Estimates +-2 sigma (discrete [A B], per sample)"
                    + ("; dotted: reachable model, grey: +-2 equation-error bound" if bound else ""), fontsize=9)
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.08, top=0.9, wspace=0.3, hspace=0.35)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
