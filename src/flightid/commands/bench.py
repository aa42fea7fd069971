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
    from flightid.evidence.bench import (
        SCALING_SIZES,
        batched_stage_table,
        batched_table,
        closed_loop_table,
        format_tables,
        identifier_table,
        scaling_table,
        stage_table,
    )

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    quick = {"updates": 40, "batch_runs": (100,)} if args.quick else {}
    say(f"flightid bench: 1/6 identifier updates ({'a few' if args.quick else 'about 15'} s) ...")
    identifiers = identifier_table(**quick)
    rounds = "3 rounds of 5 s" if args.quick else "15 rounds of 60 s"
    say(f"flightid bench: 2/6 closed loop against JSBSim alone ({rounds}) ...")
    closed_loop = closed_loop_table(**({"duration_s": 5.0, "rounds": 3} if args.quick else {}))
    say("flightid bench: 3/6 cost against unknowns and runs ...")
    scaling = scaling_table(**({"updates": 20, "sizes": SCALING_SIZES[:2]} if args.quick else {}))
    say("flightid bench: 4/6 where a closed-loop sample's time goes ...")
    stages = stage_table(**({"duration_s": 5.0, "repeats": 1} if args.quick else {}))
    say("flightid bench: 5/6 linear-plant campaigns, batched against the per-run loop ...")
    batched = batched_table(**({"runs": 20, "single_runs": 2, "duration_s": 5.0, "rounds": 1} if args.quick else {}))
    say("flightid bench: 6/6 where a batched run-sample's time goes ...")
    batched_stages = batched_stage_table(**({"runs": 20, "duration_s": 5.0, "repeats": 1} if args.quick else {}))
    print(format_tables(identifiers, closed_loop, scaling, stages, batched, batched_stages))
    return 0


def add_parsers(subparsers) -> None:
    bench = subparsers.add_parser(
        "bench", help="speed benchmarks, as ratios against baselines measured in the same run",
        description="Identifier updates against filterpy, the closed loop against JSBSim alone, MV cost against "
        "unknowns and runs, the cost of each stage of a closed-loop sample, and linear-plant campaigns batched against "
        "the per-run loop with the cost of each stage of a batched run-sample. Medians of repeats. Needs the bench "
        "extra: pip install -e '.[bench]'.")
    bench.add_argument("--quick", action="store_true",
                       help="few repeats and short runs: to see that it works, not to measure (figures are noisy)")
    bench.set_defaults(func=run_bench)
