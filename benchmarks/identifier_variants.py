"""What each identifier configuration's model predicts: the search behind docs/prediction.md.

Each configuration (an ``[estimator]`` table) flies the default scenario for ``--seeds`` seeds;
its model at 20 s, 60 s and the end is scored on the validation flights of the aircraft
(``flightid.evidence.predictions``), and the table gives the median over the seeds of its fit
minus the trim model's, points, p/r/beta, per validation group, beside the reachable model's at
the end, the median worst sensitive error against the reachable model and the tracking::

    python benchmarks/identifier_variants.py --seeds 10                    # every configuration below
    python benchmarks/identifier_variants.py --seeds 10 --only ekf,mv,wls --plant linear --duration 60
    python benchmarks/identifier_variants.py --seeds 10 --mach 0.8 --altitude-m 2000
    python benchmarks/identifier_variants.py --seeds 10 --no-excitation --only ekf,ekf_s2
"""

from __future__ import annotations

import argparse

import numpy as np

from flightid.evidence.evaluation import evaluation_of
from flightid.evidence.parallel import process_pool
from flightid.evidence.predictions import predict
from flightid.testbed.loop import run_scenario
from flightid.testbed.scenario import Scenario

#: key -> (what it is, the [estimator] table of the configuration; its other keys the defaults).
CONFIGURATIONS = {
    "ekf": ("EKF, process noise from its innovations (the default)", {"method": "ekf"}),
    "ekf_w50": ("EKF, process noise from its innovations over 50 updates", {"method": "ekf",
                "options": {"process_noise_window": 50}}),
    "ekf_fixed": ("EKF, process noise fixed at the measurement noise", {"method": "ekf",
                  "options": {"process_noise_window": 0}}),
    **{f"ekf_q{round(100 * fraction)}": (f"EKF, process noise fixed at {100 * fraction:g} %", {
        "method": "ekf", "options": {"state_process_fraction": fraction, "process_noise_window": 0}})
       for fraction in (0.01, 0.1, 0.3, 2.0)},
    "ekf_u15": ("EKF, the start model's rows (r, phi) starting at 1.5 times the measurement noise", {
        "method": "ekf", "options": {"start_model_rows_factor": 1.5}}),
    "ekf_u2": ("EKF, the start model's rows (r, phi) starting at twice the measurement noise", {
        "method": "ekf", "options": {"start_model_rows_factor": 2.0}}),
    "ekf_s15": ("EKF, process noise from its innovations, starting at 1.5 times the measurement noise", {
        "method": "ekf", "options": {"state_process_fraction": 1.5}}),
    "ekf_s2": ("EKF, process noise from its innovations, starting at twice the measurement noise", {
        "method": "ekf", "options": {"state_process_fraction": 2.0}}),
    "ekf_w1000s2": ("EKF, process noise from its innovations over 1000 updates, starting at twice the measurement "
                    "noise", {"method": "ekf",
                              "options": {"state_process_fraction": 2.0, "process_noise_window": 1000}}),
    "ekf_prs": ("EKF, rows p, r, beta", {"method": "ekf", "rows": ("p", "r", "beta")}),
    "ekf_all": ("EKF, every row", {"method": "ekf", "rows": ("p", "r", "beta", "phi")}),
    "ekf_prior": ("EKF from the trim model, prior 30 %", {"method": "ekf", "initial_fraction": 1.0,
                                                          "prior_relative_std": 0.3}),
    "ekf_cmd": ("EKF, commands as input", {"method": "ekf", "input": "command"}),
    "mv": ("MV", {"method": "mv"}),
    "mv_prior": ("MV from the trim model, prior 30 %", {"method": "mv", "initial_fraction": 1.0,
                                                        "prior_relative_std": 0.3}),
    "mv_prs": ("MV, rows p, r, beta", {"method": "mv", "rows": ("p", "r", "beta")}),
    "mv_cmd": ("MV, commands as input", {"method": "mv", "input": "command"}),
    "wls": ("WLS", {"method": "wls"}),
    "decoupled": ("decoupled", {"method": "decoupled"}),
}
GROUPS = ("regime", "other", "small")
TIMES = (20.0, 60.0)


def fly(job):
    label, seed, duration, flight, excited = job
    estimator = dict(CONFIGURATIONS[label][1])
    scenario = Scenario().replace(flight={"seed": seed, "duration_s": duration, **flight},
                                  estimator={"options": {}, **estimator},
                                  excitation={} if excited else {"kind": "none"})
    result = run_scenario(scenario)
    if not (result.completed and result.identified_any):
        return label, None
    prediction = predict(result, ceilings=False)
    scored = evaluation_of(result)
    times = list(prediction.times_s)
    at = [times.index(t) for t in TIMES if t in times[:-1]] + [len(times) - 1]
    margin = prediction.margin()[at][:, :, :3]                            # (times, groups, p r beta)
    reachable = prediction.margin("reachable")[-1][:, :3]
    return label, {"margin": margin, "reachable": reachable,
                   "worst": scored.worst_sensitive(scored.relative_error())[-1],
                   "tracking": result.summary()["tracking"]["relative_rms_error_after_15s"]}


def points(values) -> str:
    return "/".join(f"{v:+.1f}" for v in values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--plant", default="jsbsim", choices=("jsbsim", "linear"))
    parser.add_argument("--mach", type=float, default=Scenario().flight.condition.mach)
    parser.add_argument("--altitude-m", type=float, default=Scenario().flight.condition.altitude_m)
    parser.add_argument("--only", help="comma-separated keys of CONFIGURATIONS (default: every one)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-excitation", action="store_true", help="the pilot's square waves only")
    args = parser.parse_args()
    labels = args.only.split(",") if args.only else list(CONFIGURATIONS)
    flight = {"plant": args.plant, "mach": args.mach, "altitude_m": args.altitude_m}
    jobs = [(label, seed, args.duration, flight, not args.no_excitation)
            for label in labels for seed in range(args.seeds)]
    runs: dict[str, list] = {label: [] for label in labels}
    with process_pool(args.workers) as pool:
        for label, run in pool.map(fly, jobs):
            runs[label].append(run)
    times = [f"{t:g} s" for t in TIMES if t < args.duration] + [f"{args.duration:g} s"]
    columns = [f"regime {t}" for t in times] + [f"{g} {times[-1]}" for g in GROUPS[1:]]
    print(f"{args.plant} at Mach {args.mach:g}, {args.altitude_m:g} m, {args.seeds} seeds, {args.duration:g} s"
          + (", no excitation" if args.no_excitation else "") + ": "
          "validation fit minus the trim model's, points (p/r/beta), medians over the seeds\n")
    print("| configuration | completed | " + " | ".join(columns) + " | reachable, regime/other at the end "
          "| worst error vs reachable | tracking |")
    print("|---|---:|" + "---:|" * (len(columns) + 3))
    for label in labels:
        done = [r for r in runs[label] if r is not None]
        if not done:
            print(f"| {CONFIGURATIONS[label][0]} | 0 | " + " | ".join("-" for _ in columns) + " | - | - | - |")
            continue
        margin = np.median([r["margin"] for r in done], axis=0)           # (times, groups, 3)
        reachable = np.median([r["reachable"] for r in done], axis=0)
        cells = [points(margin[i, 0]) for i in range(len(times))] + [points(margin[-1, g]) for g in (1, 2)]
        worst, tracking = (np.median([r[key] for r in done]) for key in ("worst", "tracking"))
        print(f"| {CONFIGURATIONS[label][0]} | {len(done)} | " + " | ".join(cells)
              + f" | {points(reachable[0])}, {points(reachable[1])} | {100 * worst:.1f} % | {tracking:.3f} |")


if __name__ == "__main__":
    main()
