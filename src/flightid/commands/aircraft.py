"""``flightid aircraft``: which models of the jsbsim wheel trim, linearise and fly, and why not."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flightid.commands.options import check_aircraft_option, comma_separated, workers


def run_aircraft(args: argparse.Namespace) -> int:
    from flightid.aircraft.catalogue import wheel_aircraft
    from flightid.evidence.aircraft_table import markdown_table, probe_all
    from flightid.files import write_text_atomic

    names = comma_separated(args.aircraft) or list(wheel_aircraft())
    for name in names:
        check_aircraft_option(name)

    def said(row: dict) -> None:
        print(f"  {row['aircraft']}: {row['stage']}" + (f" ({row['error']})" if "error" in row else ""),
              file=sys.stderr, flush=True)

    rows = probe_all(names, fly=not args.no_flight, axis=args.axis, workers=workers(args), on_row=said)
    table = markdown_table(rows, axis=args.axis)
    print(table, end="")
    if args.out:
        print(f"wrote {write_text_atomic(args.out, table)}")
    return 0


def add_parsers(subparsers) -> None:
    aircraft = subparsers.add_parser(
        "aircraft", help="try every model of the jsbsim wheel (or those named): trim, linearise, check, fly",
        description="For each model of the jsbsim wheel (or each one named), at its default flight condition: "
        "its surfaces, the trim and the lateral linearisation of its bare airframe, the modes, the truth model "
        "against central differences of the aircraft's own derivatives, and a 60 s flight of the default "
        "scenario scored on its validation flights. Each model runs in a process of its own under a time "
        "limit; the table says how far each one got and why it stopped.")
    aircraft.add_argument("--aircraft", nargs="+", metavar="NAME,...",
                          help="the models to try, comma-separated (default: every model of the wheel)")
    aircraft.add_argument("--axis", choices=("lateral", "longitudinal"), default="lateral",
                          help="the axis tried (default lateral)")
    aircraft.add_argument("--no-flight", action="store_true", help="stop after the linearisation check")
    aircraft.add_argument("--workers", type=int, default=2, help="models tried at once (default 2)")
    aircraft.add_argument("--out", type=Path, metavar="FILE", help="also write the table (Markdown) to FILE")
    aircraft.set_defaults(func=run_aircraft)
