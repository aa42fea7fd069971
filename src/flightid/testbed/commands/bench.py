"""``flightid bench``: the speed tables (identifier updates, closed loop vs JSBSim, scaling)."""

from __future__ import annotations

import argparse

from flightid.errors import InputError


def run_bench(args: argparse.Namespace) -> int:
    try:
        import filterpy  # noqa: F401
    except ImportError:
        raise InputError("flightid bench compares against filterpy: pip install 'flightid[bench]'") from None
    from flightid.testbed.bench import closed_loop_table, format_tables, identifier_table, scaling_table

    print(format_tables(identifier_table(), closed_loop_table(), scaling_table()))
    return 0


def add_parsers(subparsers) -> None:
    bench = subparsers.add_parser("bench", help="speed benchmarks, as ratios against baselines measured in the same run",
                                  description="Identifier updates against filterpy, the closed loop against JSBSim "
                                  "alone, and MV cost against unknowns and runs. Medians of repeats.")
    bench.set_defaults(func=run_bench)
