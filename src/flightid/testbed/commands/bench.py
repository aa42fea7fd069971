"""``flightid bench``: the speed tables (identifier updates, closed loop vs JSBSim, scaling)."""

from __future__ import annotations

import argparse
import sys

from flightid.errors import InputError


def run_bench(args: argparse.Namespace) -> int:
    try:
        import filterpy  # noqa: F401  (the baseline of the identifier table)
    except ImportError:
        raise InputError("flightid bench compares against filterpy: pip install -e '.[bench]'") from None
    from flightid.testbed.bench import closed_loop_table, format_tables, identifier_table, scaling_table

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    say("flightid bench: 1/3 identifier updates (about 15 s) ...")
    identifiers = identifier_table()
    say("flightid bench: 2/3 closed loop against JSBSim alone, 15 rounds (about 20 s) ...")
    closed_loop = closed_loop_table()
    say("flightid bench: 3/3 cost against unknowns and runs (about 10 s) ...")
    scaling = scaling_table()
    print(format_tables(identifiers, closed_loop, scaling))
    return 0


def add_parsers(subparsers) -> None:
    bench = subparsers.add_parser(
        "bench", help="speed benchmarks, as ratios against baselines measured in the same run",
        description="Identifier updates against filterpy, the closed loop against JSBSim alone, and MV cost against "
        "unknowns and runs. Medians of repeats. Needs the bench extra: pip install -e '.[bench]'.")
    bench.set_defaults(func=run_bench)
