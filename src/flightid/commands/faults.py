"""``flightid faults``: the fault table (which faults the loop survives, with which estimator)."""

from __future__ import annotations

import argparse
import json

from flightid.commands.options import (
    ProgressBar,
    add_estimator_option,
    add_flight_options,
    add_out_option,
    add_parallel_options,
    estimators,
    out_folder,
    scenario_from_args,
    workers,
)
from flightid.evidence.variants import FAULT_TABLE_METHODS

#: The fault table's default length of each run, s.
FAULT_RUN_S = 90.0


def run_faults(args: argparse.Namespace) -> int:
    from flightid.evidence.fault_report import fault_cases, format_fault_table, run_fault_table
    from flightid.files import write_text_atomic

    if args.duration is None and args.config is None:
        args.duration = FAULT_RUN_S
    base = scenario_from_args(args)
    methods = estimators(args)
    out = out_folder(args)
    with ProgressBar(total=len(fault_cases(base.flight.plant)) * len(methods), desc="faults", unit="run") as bar:
        rows = run_fault_table(base, methods=methods, workers=workers(args), dask=args.dask,
                               progress=lambda done, _: bar.to(done))
    table = format_fault_table(rows)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    base.save(out / "config.toml")
    write_text_atomic(out / "faults.md", table + "\n")
    write_text_atomic(out / "faults.json", json.dumps(rows, indent=2, default=str) + "\n")
    print(f"\nwrote {out}/faults.md, faults.json and config.toml (the base scenario)")
    return 0


def add_parsers(subparsers) -> None:
    faults = subparsers.add_parser(
        "faults", help="fly each fault scenario through the closed loop and tabulate what happened",
        description="Fly the scenario once per fault (sensor dropout, outliers, a stuck sensor, aileron failure, "
        f"stuck rudder, turbulence) and estimator ({FAULT_RUN_S:g} s each unless --duration or --config say "
        "otherwise), and "
        "report survival, tracking, recovery and what the monitors did.")
    add_flight_options(faults, duration_s=FAULT_RUN_S)
    add_estimator_option(faults, default=FAULT_TABLE_METHODS, several=True)
    add_out_option(faults, "faults")
    add_parallel_options(faults)
    faults.set_defaults(func=run_faults)
