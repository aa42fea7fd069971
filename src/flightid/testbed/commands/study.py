"""``flightid study``: Monte Carlo evidence for the identifiers on the linear FC2 truth model."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from flightid.errors import InputError
from flightid.testbed.commands.linearize import add_truth_model_options, truth_model_from_args


def _floats(text: str, option: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected comma-separated numbers") from None


def run_study_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from flightid.testbed.study import VARIANTS, StudyConfig, run_study, write_study

    config = StudyConfig(
        runs=args.runs, duration_s=args.duration, horizons_s=_floats(args.horizons, "--horizons"),
        noise_scales=_floats(args.noise_scales, "--noise-scales"),
        variants=tuple(args.methods.split(",")) if args.methods else tuple(VARIANTS),
        rudder_amplitude_deg=args.rudder_deg, first_seed=args.seed, workers=args.workers)
    config.check()
    truth = truth_model_from_args(args)
    out = args.out or Path("runs") / f"study-{time.strftime('%Y%m%d-%H%M%S')}"
    with tqdm(total=config.runs * len(config.noise_scales), desc="study", unit="run", leave=False) as bar:
        result = run_study(truth, config, progress=lambda: bar.update(1))
    paths = write_study(result, out)
    print(paths[0].read_text())
    print(f"wrote {out}/: " + ", ".join(p.name for p in paths))
    return 0


def add_parsers(subparsers) -> None:
    study = subparsers.add_parser(
        "study", help="Monte Carlo study of every identifier on the linear FC2 truth model (open loop)",
        description="Many noise seeds on one open-loop input history: bias, scatter and RMS error per parameter "
        "and method at fixed horizons, the paper's most-accurate count, scatter against the filters' predicted "
        "standard deviations, and the mean-square error against updates with its slope.")
    add_truth_model_options(study)
    study.add_argument("--runs", type=int, default=200, help="noise seeds per noise level (default 200)")
    study.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run (default 300)")
    study.add_argument("--horizons", default="20,60,300", help="report times, s (default 20,60,300)")
    study.add_argument("--noise-scales", default="0.5,1,2", help="noise levels as multiples of the default (default 0.5,1,2)")
    study.add_argument("--methods", help="comma-separated: mv, mv_nobr (no bias reduction), wls, ekf, sa, bcls, iv (default all)")
    study.add_argument("--rudder-deg", type=float, default=2.0, help="rudder square-wave amplitude, deg (default 2)")
    study.add_argument("--seed", type=int, default=0, help="first noise seed (default 0)")
    study.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    study.add_argument("--out", type=Path, help="output folder (default runs/study-<time>)")
    study.set_defaults(func=run_study_command)
