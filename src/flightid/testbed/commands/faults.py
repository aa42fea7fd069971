"""``flightid faults``: the fault table (which faults the loop survives, MV against WLS)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from flightid.errors import InputError


def run_faults(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from flightid.files import write_text_atomic
    from flightid.testbed.fault_report import FAULT_CASES, format_fault_table, run_fault_table
    from flightid.testbed.scenario import Scenario

    if not args.duration > 0:
        raise InputError(f"--duration {args.duration}: expected a number of seconds > 0")
    base = Scenario().replace(flight={"duration_s": args.duration, "seed": args.seed})
    from flightid.identification import METHODS
    from flightid.testbed.commands.fly import methods_from

    methods = methods_from(args.estimators, allowed=(*METHODS, "mv_rw"))
    with tqdm(total=len(FAULT_CASES) * len(methods), desc="faults", unit="run", leave=False) as bar:
        rows = run_fault_table(base, methods=methods, progress=lambda: bar.update(1))
    table = format_fault_table(rows)
    print(table)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "faults.md", table + "\n")
        write_text_atomic(out / "faults.json", json.dumps(rows, indent=2, default=str) + "\n")
        print(f"\nwrote {out}/faults.md and faults.json")
    return 0


def add_parsers(subparsers) -> None:
    faults = subparsers.add_parser("faults", help="run the fault scenarios through the closed loop and tabulate them",
                                   description="Fly each fault scenario (sensor dropout, outliers, stuck sensor, aileron "
                                   "failure, stuck rudder, turbulence) with each estimator and report survival, "
                                   "tracking and recovery time.")
    faults.add_argument("--duration", type=float, default=90.0, help="simulated seconds per run (default 90)")
    faults.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    faults.add_argument("--estimators", default="mv,mv_rw,wls",
                        help="comma-separated methods; mv_rw is MV with a random walk (default mv,mv_rw,wls)")
    faults.add_argument("--out", type=Path, default=Path("runs") / f"faults-{time.strftime('%Y%m%d-%H%M%S')}",
                        help="folder for faults.md and faults.json")
    faults.set_defaults(func=run_faults)
