"""Speed benchmarks (``flightid bench``): ratios against a baseline measured in the same run.

1. Identifier updates per second: single-run MV, WLS and EKF and batched MV and WLS, against
   filterpy's ``KalmanFilter`` doing the same recursive least-squares update (F = I, H = C(k)).
2. The closed loop on JSBSim (identifier, state filter, controller, recording) against JSBSim
   stepping alone, the same number of 120 Hz steps: with the default scenario's identifier and
   with MV, so that the two loops are measured in the same run.
3. How the cost grows with the number of unknowns (12, 24, 48, 96) and with the number of runs.
4. Where a closed-loop sample's time goes, stage by stage, on JSBSim and on the linear plant.
5. Linear-plant campaigns: the batched loop (many seeds stepped together) against the per-run
   loop, in run-samples per second, alone and with each run's scoring as a campaign task does it.
6. Where a batched run-sample's time goes, and what scoring its run adds.

The machines are shared and noisy: each figure is the median of several repeats; the closed
loop's ratio is the median of 15 rounds' ratios, each round running every workload in turn.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable

import jsbsim
import numpy as np
import scipy
from threadpoolctl import threadpool_info

from flightid.aircraft.flight import JSBSimFlight
from flightid.aircraft.truth_model import build_truth_model
from flightid.identification.batched import BatchedEstimator
from flightid.identification.minimum_variance import MinimumVariance
from flightid.identification.registry import make_estimator
from flightid.identification.structure import ParameterStructure, pseudo_measurement, regressor
from flightid.testbed.loop import ClosedLoop
from flightid.testbed.parts import truth_for
from flightid.testbed.scenario import Scenario

REPEATS = 7


def interleaved_times(works: list[Callable[[], None]], *, rounds: int = REPEATS) -> list[list[float]]:
    """Wall times of each work (one list per work, one entry per round, after one warm-up call
    each), run in turn round after round, so that a change of load on a shared machine falls on
    all of them alike."""
    for work in works:
        work()
    times = [[] for _ in works]
    for _ in range(rounds):
        for work, bucket in zip(works, times, strict=True):
            started = time.perf_counter()
            work()
            bucket.append(time.perf_counter() - started)
    return times


def median_seconds(work: Callable[[], None], *, repeats: int = REPEATS) -> float:
    """Median wall time of ``work()`` over ``repeats`` calls (one warm-up call first)."""
    return statistics.median(interleaved_times([work], rounds=repeats)[0])


def machine_info() -> str:
    blas = ", ".join(f"{i['internal_api']} {i.get('version', '')} ({i['num_threads']} threads)"
                     for i in threadpool_info())
    return (f"{platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, "
            f"scipy {scipy.__version__}, JSBSim {jsbsim.__version__}" + (f", BLAS {blas}" if blas else ""))


def _structure_and_data(n_states: int, n_inputs: int, *, all_rows: bool, samples: int, seed: int = 0):
    """A stable random system (or FC2) with its simulated noisy samples for the update benchmarks."""
    rng = np.random.default_rng(seed)
    if not all_rows:
        theta = build_truth_model().theta
        structure = ParameterStructure.fc2(theta)
    else:
        A = rng.normal(size=(n_states, n_states))
        A *= 0.9 / max(abs(np.linalg.eigvals(A)))
        theta = np.hstack([A, rng.normal(size=(n_states, n_inputs))])
        structure = ParameterStructure.rows_unknown(theta, range(n_states))
    n, m = structure.n_states, structure.n_inputs
    u = np.sign(rng.normal(size=(samples, m))) * 0.1
    x = np.zeros((samples + 1, n))
    for k in range(samples):
        x[k + 1] = theta[:, :n] @ x[k] + theta[:, n:] @ u[k]
    sigma = np.full(n, 0.01)
    y = x + rng.normal(size=x.shape) * sigma
    return structure, theta, y, u, sigma


def _single_run_rate(estimator, q0, y, u, updates: int, repeats: int = REPEATS) -> float:
    """Updates per second of one estimator on one run (the updates only: estimates are values,
    so every repeat starts from the same initial one)."""
    initial = estimator.initial(q0=q0)

    def run():
        estimate = initial
        for k in range(updates):
            estimate = estimator.update(estimate, y=y[k], u=u[k], y_next=y[k + 1])

    return updates / median_seconds(run, repeats=repeats)


def _batched_rate(batch, q0, Y, U, steps: int) -> float:
    """Run-updates per second of a batched estimator on stacked runs Y (R, N+1, n), U (R, N, m)
    (the updates only, from one initial estimate)."""
    runs = Y.shape[0]
    initial = batch.initial(q0=np.repeat(q0[None], runs, 0))

    def run():
        estimate = initial
        for k in range(steps):
            estimate = batch.update(estimate, y=Y[:, k], u=U[:, k], y_next=Y[:, k + 1])

    return runs * steps / median_seconds(run, repeats=3)


def identifier_table(*, updates: int = 400, batch_runs: tuple[int, ...] = (100, 1000, 10000)) -> list[tuple]:
    """Rows (what, run-updates per second, ratio to filterpy) for the FC2 structure."""
    from filterpy.kalman import KalmanFilter  # the baseline: an optional extra (flightid[bench])

    structure, theta, y, u, sigma = _structure_and_data(4, 2, all_rows=False, samples=updates + 1)
    q0 = 0.5 * structure.unknowns(theta)
    rows = []

    # Baseline: filterpy's KalmanFilter as recursive least squares on z = C q + e.
    phis = np.hstack([y[:-1], u])
    Cs = [regressor(structure, phi) for phi in phis]
    zs = [pseudo_measurement(structure, phi, y_next) for phi, y_next in zip(phis, y[1:], strict=True)]

    def filterpy_run():
        kf = KalmanFilter(dim_x=structure.n_unknowns, dim_z=structure.n_states)
        kf.x, kf.P, kf.R, kf.Q = q0.copy(), np.diag((np.abs(q0) + 1) ** 2), np.diag(sigma**2), np.zeros((12, 12))
        for C, z in zip(Cs[:updates], zs[:updates], strict=True):
            kf.update(z, H=C)

    baseline = updates / median_seconds(filterpy_run)
    rows.append(("filterpy KalmanFilter.update (RLS), single run", baseline, 1.0))
    for method in ("mv", "wls", "ekf"):
        rate = _single_run_rate(make_estimator(method, structure=structure, noise_std=sigma, ell=1), q0, y, u, updates)
        rows.append((f"{method} single run ({1e6 / rate:.0f} us per update)", rate, rate / baseline))
    # The second compiled layout's reason: one run through the runs-last (batch) kernel instead.
    one = BatchedEstimator(make_estimator("mv", structure=structure, noise_std=sigma, ell=1))
    rate = _batched_rate(one, q0, y[None], u[None], updates)
    rows.append((f"mv single run, runs-last kernel ({1e6 / rate:.0f} us per update)", rate, rate / baseline))
    for method in ("mv", "wls"):
        for runs in batch_runs:
            batch = BatchedEstimator(make_estimator(method, structure=structure, noise_std=sigma, ell=1))
            Y = np.repeat(y[None], runs, 0) + np.random.default_rng(1).normal(size=(runs,) + y.shape) * 1e-4
            rate = _batched_rate(batch, q0, Y, np.repeat(u[None], runs, 0), max(5, min(updates, 200_000 // runs)))
            rows.append((f"{method} batched, {runs} runs", rate, rate / baseline))
    return rows


def closed_loop_table(*, duration_s: float = 60.0, rounds: int = 15) -> list[tuple]:
    """JSBSim stepping alone against the whole closed loop on JSBSim, same simulated time: the
    default scenario's loop (its identifier named in the row) and, when that is not MV, the same
    loop flown with MV."""
    scenario = Scenario().replace(flight={"duration_s": duration_s})
    loops = {scenario.estimator.method: scenario}                 # identifier -> the scenario flying it
    loops.setdefault("mv", scenario.replace(estimator={"method": "mv"}))
    truth = truth_for(scenario)
    steps = int(round(duration_s * 120))

    def jsbsim_alone():
        flight = JSBSimFlight(condition=truth.condition, hold=None)
        run = flight.fdm.run
        for _ in range(steps):
            run()

    def jsbsim_with_hold():
        flight = JSBSimFlight(condition=truth.condition)
        flight.step(surfaces_rad=np.zeros(2), duration_s=duration_s)

    def closed_loop(flown: Scenario) -> Callable[[], None]:
        return lambda: ClosedLoop(flown, truth=truth).run()

    alone, hold, *closed = interleaved_times(
        [jsbsim_alone, jsbsim_with_hold, *(closed_loop(flown) for flown in loops.values())], rounds=rounds)

    def ratio(times):   # the median of the rounds' ratios: a round's load falls on both alike
        return statistics.median(a / t for a, t in zip(alone, times, strict=True))

    return [
        ("JSBSim F-16 stepping alone (120 Hz)", steps / statistics.median(alone), 1.0),
        ("JSBSim + altitude/Mach hold (a JSBSim system)", steps / statistics.median(hold), ratio(hold)),
        *((f"closed loop: JSBSim + hold + {method.upper()} + state filter + controller",
           steps / statistics.median(times), ratio(times)) for method, times in zip(loops, closed, strict=True)),
    ]


#: The closed loop's stages, as (label, the loop part, the methods of it the loop calls).
STAGES = (
    ("plant step", "plant", ("step",)),
    ("measurement and sensor faults", "faults", ("measure",)),
    ("monitor (screening, gate, change and stuck detection)", "monitor",
     ("screen", "gate", "after_filter", "surfaces", "after_identification")),
    ("state filter", "state_filter", ("update",)),
    ("identifier update", "identifier", ("update",)),
    ("controller adaptation", "controller", ("adapt",)),
    ("control law", "controller", ("command",)),
    ("actuator faults and the identifier's input", "faults", ("actuate", "surface_reading", "follows_command")),
    ("reference model", "reference", ("step",)),
)
REST = "the loop's own code: recording, events, the excitation"


def _timed(method: Callable, clock: dict, label: str) -> Callable:
    def timed(*args, **kwargs):
        started = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            clock[label] = clock.get(label, 0.0) + time.perf_counter() - started
    return timed


def stage_table(*, duration_s: float = 60.0, repeats: int = 5) -> dict[str, list[tuple[str, float, float]]]:
    """Where a sample's time goes: per plant (JSBSim, linear) of the default scenario, rows (stage,
    microseconds per sample, share of the sample), medians over ``repeats`` runs. Each stage is
    the loop's own part, clocked around the calls the loop makes (two clock reads a call, about
    0.1 us); the rest is the loop's own code between them."""
    tables = {}
    for plant in ("jsbsim", "linear"):
        scenario = Scenario().replace(flight={"duration_s": duration_s, "plant": plant})
        truth = truth_for(scenario)
        per_run = []
        for _ in range(repeats):
            loop = ClosedLoop(scenario, truth=truth)
            clock: dict[str, float] = {}
            for label, part, methods in STAGES:
                target = getattr(loop.parts, part)
                for name in methods:
                    # An instance attribute shadows the method for this run's loop alone
                    # (object.__setattr__: some parts are frozen dataclasses).
                    object.__setattr__(target, name, _timed(getattr(target, name), clock, label))
            started = time.perf_counter()
            result = loop.run()
            total = time.perf_counter() - started
            per_run.append({**clock, REST: total - sum(clock.values()), "total": total,
                            "samples": result.counts.samples})
        rows = []
        for label in [label for label, _, _ in STAGES] + [REST]:
            per_sample = statistics.median(run.get(label, 0.0) / run["samples"] for run in per_run)
            share = statistics.median(run.get(label, 0.0) / run["total"] for run in per_run)
            rows.append((label, 1e6 * per_sample, share))
        rows.append(("one sample in all", 1e6 * statistics.median(r["total"] / r["samples"] for r in per_run), 1.0))
        tables[f"{plant} plant, {scenario.estimator.method.upper()}"] = rows
    return tables


def _linear_campaign(runs: int, duration_s: float) -> tuple[Scenario, list]:
    """The default scenario on the linear plant with MV, and the tasks of a campaign of ``runs`` seeds."""
    from flightid.evidence.campaign import campaign_tasks

    base = Scenario().replace(flight={"plant": "linear", "duration_s": duration_s}, estimator={"method": "mv"})
    return base, campaign_tasks(runs=runs, grid={}, estimators=["mv"])


def batched_table(*, runs: int = 100, single_runs: int = 5, duration_s: float = 60.0,
                  rounds: int = 5) -> list[tuple]:
    """Linear-plant campaigns: rows (what, run-samples per second, ratio to the per-run loop) for the
    loop alone, per-run (``single_runs`` seeds one after another) and batched (``runs`` seeds
    stepped together), then for a campaign's tasks (the loop and the scoring of each run: its
    evaluation, validation fit and results row) flown either way. Medians of ``rounds``
    interleaved rounds; each ratio is the median of the rounds' ratios."""
    from flightid.evidence.campaign import run_tasks, task_row
    from flightid.testbed.batched_loop import run_batch
    from flightid.testbed.loop import run_scenario

    base, tasks = _linear_campaign(runs, duration_s)
    scenarios = [task.scenario(base) for task in tasks]
    truth = truth_for(base)
    samples = scenarios[0].n_samples + 1
    single, batched, single_tasks, batched_tasks = interleaved_times([
        lambda: [run_scenario(scenario, truth=truth) for scenario in scenarios[:single_runs]],
        lambda: run_batch(scenarios, truth=truth),
        lambda: [task_row(task, scenario, run_scenario(scenario, truth=truth))
                 for task, scenario in zip(tasks[:single_runs], scenarios, strict=False)],
        lambda: run_tasks(tasks, base)], rounds=rounds)

    def rate(times, flown):
        return flown * samples / statistics.median(times)

    def ratio(times, baseline):
        return statistics.median((runs / t) / (single_runs / s) for s, t in zip(baseline, times, strict=True))

    return [("loop, per run (one seed after another)", rate(single, single_runs), 1.0),
            (f"loop, batched ({runs} seeds stepped together)", rate(batched, runs), ratio(batched, single)),
            ("campaign task (loop + scoring the run), per run", rate(single_tasks, single_runs), 1.0),
            ("campaign task, batched", rate(batched_tasks, runs), ratio(batched_tasks, single_tasks))]


#: A batched run-sample's stages: (label, the batch's method the loop calls).
BATCH_STAGES = (("state filter and its gate (with change detection)", "_filter"),
                ("identifier update (with the divergence watch)", "_identify"),
                ("controller adaptation", "_adapt"))
BATCH_REST = "control law, plant step, recording"


def batched_stage_table(*, runs: int = 100, duration_s: float = 60.0, repeats: int = 5) -> list[tuple]:
    """Where a batched linear run-sample's time goes, then a campaign's scoring of the run: rows
    (stage, microseconds per run-sample, share of the task), medians over ``repeats``."""
    from flightid.evidence.campaign import task_row
    from flightid.evidence.evaluation import evaluate
    from flightid.evidence.predictions import predict
    from flightid.testbed.batched_loop import _Batch

    base, tasks = _linear_campaign(runs, duration_s)
    scenarios = [task.scenario(base) for task in tasks]
    truth = truth_for(base)
    labels = [label for label, _ in BATCH_STAGES] + [
        BATCH_REST, "scoring: evaluation (reachable model, bounds)", "scoring: validation fit",
        "scoring: the rest of the row (summary, fingerprint)"]
    measured = []
    for repeat in range(repeats + 1):                 # the first: a warm-up (the validation set is flown once)
        batch, clock = _Batch(scenarios, truth), {}
        for label, name in BATCH_STAGES:
            setattr(batch, name, _timed(getattr(batch, name), clock, label))     # this batch's methods alone
        started = time.perf_counter()
        batch.fly()
        clock[BATCH_REST] = time.perf_counter() - started - sum(clock.values())
        results = [batch.result(r) for r in range(runs)]
        times = [time.perf_counter()]
        for result in results:
            result.figures["evaluation"] = evaluate(result)
        times.append(time.perf_counter())
        for result in results:
            predict(result, ceilings=False)
        times.append(time.perf_counter())
        for task, scenario, result in zip(tasks, scenarios, results, strict=True):
            task_row(task, scenario, result)              # with the evaluation kept, the prediction again
        times.append(time.perf_counter())
        evaluation, prediction, row = np.diff(times)
        clock.update({labels[-3]: evaluation, labels[-2]: prediction, labels[-1]: row - prediction})
        if repeat:
            measured.append(clock)
    run_samples = runs * (scenarios[0].n_samples + 1)
    rows = [(label, 1e6 * statistics.median(c[label] / run_samples for c in measured),
             statistics.median(c[label] / sum(c.values()) for c in measured)) for label in labels]
    total = statistics.median(sum(c.values()) / run_samples for c in measured)
    rows.append(("one run-sample in all", 1e6 * total, 1.0))
    return rows


#: (states, inputs, every row unknown) of the scaling table: 12, 24, 48 and 96 unknowns.
SCALING_SIZES = ((4, 2, False), (4, 2, True), (6, 2, True), (8, 4, True))


def scaling_table(*, updates: int = 200, sizes=SCALING_SIZES) -> list[tuple]:
    """MV cost per update against the number of unknowns, single run and 10 to 1000 runs batched."""
    rows = []
    for n, m, all_rows in sizes:
        structure, theta, y, u, sigma = _structure_and_data(n, m, all_rows=all_rows, samples=updates + 1)
        q0 = 0.5 * structure.unknowns(theta)
        mv = MinimumVariance(structure=structure, noise_std=sigma, ell=1)
        per_update = 1.0 / _single_run_rate(mv, q0, y, u, updates, repeats=3)
        batch = BatchedEstimator(mv)
        timings = [1.0 / _batched_rate(batch, q0, np.repeat(y[None], runs, 0), np.repeat(u[None], runs, 0), 20)
                   for runs in (10, 100, 1000)]
        rows.append((structure.n_unknowns, per_update, *timings))
    return rows


def format_tables(identifiers, closed_loop, scaling, stages=None, batched=None, batched_stages=None) -> str:
    lines = [f"machine: {machine_info()}", "", "1. Identifier updates (FC2, 12 unknowns), medians",
             f"  {'what':<60}{'run-updates/s':>15}{'x filterpy':>12}"]
    lines += [f"  {what:<60}{rate:>15,.0f}{ratio:>12.2f}" for what, rate, ratio in identifiers]
    lines += ["", "2. Closed loop on JSBSim against JSBSim alone (the default scenario, and with MV), medians",
              f"  {'what':<60}{'steps/s':>15}{'x JSBSim':>12}"]
    lines += [f"  {what:<60}{rate:>15,.0f}{ratio:>12.2f}" for what, rate, ratio in closed_loop]
    lines += ["", "3. MV cost per run-update (microseconds) against unknowns and runs",
              f"  {'unknowns':>9}{'single':>10}{'10 runs':>10}{'100 runs':>10}{'1000 runs':>11}"]
    lines += [f"  {p:>9}{1e6 * a:>10.1f}{1e6 * b:>10.1f}{1e6 * c:>10.1f}{1e6 * d:>11.2f}" for p, a, b, c, d in scaling]
    for title, rows in (stages or {}).items():
        lines += ["", f"4. Where a sample's time goes: the default scenario on the {title}, medians",
                  f"  {'stage':<60}{'us/sample':>15}{'share':>12}"]
        lines += [f"  {stage:<60}{cost:>15.1f}{100 * share:>11.0f}%" for stage, cost, share in rows]
    if batched:
        lines += ["", "5. Linear-plant campaigns: the batched loop against the per-run loop (MV), medians",
                  f"  {'what':<60}{'run-samples/s':>15}{'x per-run':>12}"]
        lines += [f"  {what:<60}{rate:>15,.0f}{ratio:>12.1f}" for what, rate, ratio in batched]
    if batched_stages:
        lines += ["", "6. Where a batched linear run-sample's time goes, and its run's scoring, medians",
                  f"  {'stage':<60}{'us/run-sample':>15}{'share':>12}"]
        lines += [f"  {stage:<60}{cost:>15.2f}{100 * share:>11.0f}%" for stage, cost, share in batched_stages]
    return "\n".join(lines)
