"""``flightid campaign``: closed-loop runs over seeds x grid x estimators, in parallel, resumable."""

from __future__ import annotations

import argparse
import time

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
from flightid.errors import InputError
from flightid.files import write_text_atomic


def run_campaign_command(args: argparse.Namespace) -> int:
    from flightid.evidence.campaign import campaign_tasks, parse_grid, run_campaign, summarize, summary_column
    from flightid.evidence.plots import plot_campaign
    from flightid.testbed.run_folder import write_json_atomic

    if args.runs < 1:
        raise InputError(f"--runs {args.runs}: expected an integer >= 1")
    if args.resume and args.out is None:
        raise InputError("--resume: give --out, the folder of the campaign to continue")
    methods = estimators(args)
    grid = parse_grid(args.grid)
    base = scenario_from_args(args)
    out = out_folder(args)
    tasks = campaign_tasks(runs=args.runs, grid=grid, estimators=methods, first_seed=base.flight.seed)
    started = time.perf_counter()
    with ProgressBar(total=len(tasks), desc="campaign", unit="run") as bar:
        table = run_campaign(base, tasks, out=out, workers=workers(args), dask=args.dask, resume=args.resume,
                             progress=lambda done, _: bar.to(done))
    wall = time.perf_counter() - started
    columns = table.columns_with(summary_column)         # read from results.csv once, for both
    text, records = summarize(columns, grid_keys=list(grid) or ["noise_scale"])
    write_text_atomic(out / "summary.md", text)
    write_json_atomic(out / "summary.json", {"tasks": len(tasks), "finished": table.finished, "groups": records,
                                             "wall_time_s": wall, "backend": args.dask or f"processes x{args.workers}"})
    plot_campaign(records, columns, path=out / "campaign.png")
    print(text)
    print(f"{table.finished} of {len(tasks)} runs in {out}/results.csv; this invocation took {wall:.1f} s")
    return 0


def add_parsers(subparsers) -> None:
    campaign = subparsers.add_parser(
        "campaign", help="many closed-loop runs: seeds x grid x estimators, in parallel, resumable",
        description="Run the scenario for every seed, grid point and estimator in a local process pool or on Dask. "
        "Each finished run is appended to FOLDER/results.csv at once; --resume runs only what is missing (and "
        "refuses a folder made with another scenario).")
    add_flight_options(campaign)
    add_estimator_option(campaign, default=("mv", "wls"), several=True)
    add_out_option(campaign, "campaign")
    campaign.add_argument("--runs", type=int, default=100,
                          help="seeds per grid point and estimator, from --seed on (default 100)")
    campaign.add_argument("--grid", metavar="KEY=VALUE,...",
                          help="conditions, each KEY=comma-separated values, the keys separated by spaces: mach, "
                               "altitude_m (m), noise_scale (multiples of the default noise), plant, excitation; "
                               'e.g. "mach=0.6,0.9 altitude_m=3000,6000 noise_scale=0.5,1,2"')
    add_parallel_options(campaign)
    campaign.add_argument("--resume", action="store_true",
                          help="continue the campaign in --out, running only missing tasks")
    campaign.set_defaults(func=run_campaign_command)
