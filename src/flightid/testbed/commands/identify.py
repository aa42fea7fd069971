"""``flightid identify``: run an identifier on a CSV of recorded states and inputs.

The CSV has a header row; a time column (``--time``, default ``time``), the state columns and the
input columns, in SI units: rates in rad/s, angles and surface deflections in rad (as the truth
model and history.csv). Row k holds y(k) and u(k); the last row's inputs are not used. The
matrices are printed with the standard errors of the identified entries.
"""

from __future__ import annotations

import argparse
import csv
import io
import json

import numpy as np

from flightid.errors import InputError
from flightid.files import read_text
from flightid.identification.registry import METHODS
from flightid.testbed.commands.options import add_estimator_option, estimators
from flightid.testbed.scenario import DEFAULT_NOISE_STD_DEG


def add_parsers(subparsers) -> None:
    parser = subparsers.add_parser("identify", help="identify [A B] from a CSV of states and inputs",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--csv", required=True, help="CSV file with a header row (rad/s, rad)")
    parser.add_argument("--time", default="time", help="name of the time column (default: time)")
    parser.add_argument("--states", default="p,r,beta,phi", help="state columns (default: p,r,beta,phi)")
    parser.add_argument("--inputs", default="aileron,rudder", help="input columns (default: aileron,rudder)")
    add_estimator_option(parser, allowed=METHODS, default=("mv",), several=False)
    parser.add_argument("--noise-std-deg", default=",".join(f"{s:g}" for s in DEFAULT_NOISE_STD_DEG),
                        help="measurement-noise sigma per state, deg/s for rates and deg for angles, comma "
                             f"separated (default {','.join(f'{s:g}' for s in DEFAULT_NOISE_STD_DEG)})")
    parser.add_argument("--ell", type=int, default=None, help="identification period (default: the method's)")
    parser.add_argument("--unknown-rows", default="1,3", help="1-based rows of [A B] to identify (default: 1,3)")
    parser.add_argument("--theta0-json", default=None,
                        help="the initial [A B]: a truth-model JSON (flightid linearize --json) or a JSON list of "
                             "rows; the known rows are taken from it (without it they are zero, so give it for "
                             "real data)")
    parser.set_defaults(func=run)


def read_theta0(path: str, n: int, m: int) -> np.ndarray:
    """[A B] (n, n+m) from a truth-model JSON file or a JSON list of rows."""
    from flightid.aircraft.truth_model import TruthModel

    text = read_text(path, what="initial [A B]")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: line {error.lineno}: not valid JSON ({error.msg})") from None
    if isinstance(data, dict):
        theta0 = TruthModel.from_dict(data, source=path).theta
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


def read_csv(path: str, time: str, columns: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), data (K, len(columns))) from a CSV; InputError names file, line and column."""
    with io.StringIO(read_text(path, what="CSV"), newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{path}: empty file; expected a header row with {[time] + columns}.")
        header = [h.strip() for h in header]
        missing = [c for c in [time] + columns if c not in header]
        if missing:
            raise InputError(f"{path}, line 1: missing column(s) {missing}; the header has {header}.")
        index = [header.index(c) for c in [time] + columns]
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row:
                continue
            values = []
            for name, i in zip([time] + columns, index, strict=True):
                cell = row[i].strip() if i < len(row) else ""
                try:
                    values.append(float(cell))
                except ValueError:
                    raise InputError(f"{path}, line {line}, column {name!r}: {cell!r} is not a number "
                                     "(expected a number, or nan for a missing sample).") from None
            rows.append(values)
    if len(rows) < 2:
        raise InputError(f"{path}: {len(rows)} data row(s); expected at least 2.")
    data = np.array(rows)
    return data[:, 0], data[:, 1:]


def run(args) -> int:
    from flightid.identification.recorded import identify
    from flightid.identification.structure import ParameterStructure

    states = [s.strip() for s in args.states.split(",") if s.strip()]
    inputs = [s.strip() for s in args.inputs.split(",") if s.strip()]
    n, m = len(states), len(inputs)
    sigma = np.radians(_floats(args.noise_std_deg, "noise-std-deg", n))
    rows = [int(r) - 1 for r in _floats(args.unknown_rows, "unknown-rows")]
    if any(not 0 <= r < n for r in rows):
        raise InputError(f"--unknown-rows {args.unknown_rows!r}: rows must be in 1..{n}.")
    _, data = read_csv(args.csv, args.time, states + inputs)
    y, u = data[:, :n], data[:-1, n:]
    theta0 = read_theta0(args.theta0_json, n, m) if args.theta0_json else np.zeros((n, n + m))
    structure = ParameterStructure.rows_unknown(theta0, rows, state_names=states, input_names=inputs)
    result = identify(y, u, structure, method=estimators(args)[0], noise_std=sigma, theta0=theta0, ell=args.ell)
    std = np.full((n, n + m), np.nan)
    std[structure.mask] = result.std
    print(f"method {result.method}: {result.estimate.updates} updates, {result.estimate.skipped} skipped; "
          f"options {result.options}")
    width = max(len(c) for c in states + inputs) + 1
    for label, cols in (("A", range(n)), ("B", range(n, n + m))):
        print(f"{label}:")
        names = (states + inputs)
        print(" " * (width + 1) + "".join(f"{names[j]:>22}" for j in cols))
        for i in range(n):
            cells = []
            for j in cols:
                value = result.theta[i, j]
                cells.append(f"{value:>10.5f} +- {std[i, j]:<8.5f}" if structure.mask[i, j]
                             else f"{value:>10.5f} {'(known)':<11}")
            print(f"{states[i]:>{width}} " + "".join(f"{c:>22}" for c in cells))
    return 0
