"""The fault table (``flightid faults``): which faults the closed loop survives, and how well.

Every case flies the base scenario (by default the default one: the JSBSim F-16 at FC2) with one
fault, with each estimator, on the same noise draw. Reported per run, with its plant: survived
(completed), roll-rate tracking after 15 s, tracking in the
30 s after the fault's onset, and the time after onset until tracking is back within 1.5 times
its pre-fault level (5 s windows); for the aileron failure also the time until the b11 estimate
is within 10 % of the new effective value and stays there.
"""

from __future__ import annotations

import math

import numpy as np

from flightid.evidence.parallel import completed
from flightid.evidence.variants import FAULT_TABLE_METHODS
from flightid.testbed.loop import run_scenario
from flightid.testbed.parts import truth_for
from flightid.testbed.scenario import Scenario


def _sensor_cases(dropped: str, stuck: str) -> list[tuple[str, dict]]:
    """No fault, then the sensor faults: ``dropped`` drops out, all drop out, outliers, ``stuck`` sticks."""
    return [
        ("no fault", {}),
        (f"{dropped} sensor dropout 30-35 s",
         {"dropout_state": dropped, "dropout_start_s": 30.0, "dropout_end_s": 35.0}),
        ("all sensors dropout 30-32 s", {"dropout_state": "all", "dropout_start_s": 30.0, "dropout_end_s": 32.0}),
        ("outliers 2 %, 10 sigma", {"outlier_rate": 0.02}),
        (f"{stuck} sensor stuck 30-40 s", {"stuck_state": stuck, "stuck_start_s": 30.0, "stuck_end_s": 40.0}),
    ]


TURBULENCE = ("moderate turbulence", {"turbulence_severity": 4})
#: (label, [faults] keys). Onsets at 30 s so each run has a fault-free stretch to compare with.
FAULT_CASES = _sensor_cases("p", "r") + [
    ("aileron effectiveness 50 % at 30 s", {"aileron_effectiveness": 0.5, "aileron_loss_time_s": 30.0}),
    ("rudder stuck at 5 deg at 30 s", {"rudder_stuck_deg": 5.0, "rudder_stuck_time_s": 30.0}),
    TURBULENCE,
]
#: The cases of a longitudinal flight: the same sensor and air faults on its own states (the
#: aileron and rudder faults have no surface to act on there).
LONGITUDINAL_FAULT_CASES = _sensor_cases("q", "alpha") + [TURBULENCE]
#: Cases that need the nonlinear aircraft (JSBSim's turbulence model).
JSBSIM_ONLY = (TURBULENCE[0],)
WINDOW_S = 5.0


def estimator_choice(label: str) -> dict:
    """The [estimator] keys of a table column: the method name, any form the registry resolves
    (``mv_rw``, MV with a random walk scaled to the start model, among them)."""
    return {"method": label, "options": {}}


def _onset(faults: dict) -> float:
    times = [faults.get(k, math.inf)
             for k in ("dropout_start_s", "stuck_start_s", "aileron_loss_time_s", "rudder_stuck_time_s")]
    return min(times)


def _windowed_ratio(result, start: float, end: float) -> float:
    t = result.column("time_s")
    window = (t >= start) & (t < end)
    if not window.any():
        return math.nan
    tracked = result.scenario.axis.tracked_state
    model = result.column(f"model_{tracked}")[window]
    error = result.column(f"true_{tracked}")[window] - model
    return float(np.sqrt(np.mean(error**2)) / max(np.sqrt(np.mean(model**2)), 1e-12))


def fault_metrics(result, faults: dict) -> dict:
    """The figures of one run of the fault table."""
    summary = result.summary()
    onset = _onset(faults)
    row = {"survived": summary["completed"], "end_reason": summary["end_reason"],
           "tracking_ratio": summary["tracking"]["relative_rms_error_after_15s"],
           "after_fault_ratio": math.nan, "recovery_s": math.nan, "b11_within_10pct_s": math.nan,
           **{k: summary["counts"][k] for k in ("missing_measurements", "rejected_measurements", "estimator_resets",
                                                "change_detections", "divergence_warnings", "stuck_detections",
                                                "stuck_surface_detections")}}
    if math.isfinite(onset) and summary["completed"]:
        row["after_fault_ratio"] = _windowed_ratio(result, onset, onset + 30.0)
        before = _windowed_ratio(result, 15.0, onset)
        end = result.column("time_s")[-1]
        for start in np.arange(onset, end - WINDOW_S + 1e-9, result.truth.dt):
            if _windowed_ratio(result, start, start + WINDOW_S) <= 1.5 * before:
                row["recovery_s"] = float(start - onset)
                break
    if "aileron_effectiveness" in faults and summary["completed"]:
        j = list(result.parameter_names).index("b11")
        target = result.true_parameters[j] * faults["aileron_effectiveness"]
        t, b11 = result.column("time_s"), result.column("b11")
        outside = np.flatnonzero((t >= onset) & (np.abs(b11 - target) > 0.1 * abs(target)))
        last = outside[-1] if len(outside) else None
        if last is None:
            row["b11_within_10pct_s"] = 0.0
        elif last + 1 < len(t):
            row["b11_within_10pct_s"] = float(t[last + 1] - onset)
    return row


def fault_cases(plant: str, *, axis: str = "lateral") -> list[tuple[str, dict]]:
    """The cases of :data:`FAULT_CASES` (:data:`LONGITUDINAL_FAULT_CASES` on that axis) that ``plant``
    can fly."""
    cases = LONGITUDINAL_FAULT_CASES if axis == "longitudinal" else FAULT_CASES
    return [(label, faults) for label, faults in cases if plant == "jsbsim" or label not in JSBSIM_ONLY]


def run_fault_table(base: Scenario, *, methods=FAULT_TABLE_METHODS, workers: int = 1, dask: str | None = None,
                    progress=None) -> list[dict]:
    """Fly every case of :data:`FAULT_CASES` the base scenario's plant can fly, with each method;
    one row per run, in the table's order (stopping early at a Ctrl-C or SIGTERM). Each case's
    faults go on top of the base scenario's own ``[faults]`` (none by default; ``--fault`` sets a
    background fault for the whole table). The runs are flown in ``workers`` processes or on a
    Dask cluster (:func:`flightid.evidence.parallel.completed`); ``progress(done, total)`` after each."""
    cells = [(label, faults, method) for label, faults in fault_cases(base.flight.plant, axis=base.flight.axis)
             for method in methods]
    rows = []
    for row in completed(_fault_run, cells, workers=workers, dask=dask, base=base, truth=truth_for(base)):
        rows.append(row)
        if progress:
            progress(len(rows), len(cells))
    order = {(label, method): index for index, (label, _, method) in enumerate(cells)}
    return sorted(rows, key=lambda row: order[row["fault"], row["estimator"]])


def _fault_run(cell: tuple[str, dict, str], *, base: Scenario, truth) -> dict:
    label, faults, method = cell
    result = run_scenario(base.replace(faults=faults, estimator=estimator_choice(method)), truth=truth)
    return {"fault": label, "plant": base.flight.plant, "estimator": method, **fault_metrics(result, faults)}


def format_fault_table(rows: list[dict]) -> str:
    def number(value, digits=3, unit=""):
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}{unit}"

    lines = ["| fault | plant | estimator | survived | tracking after 15 s | 30 s after onset | "
             "back to 1.5x pre-fault | "
             "b11 within 10 % | rejected | missing | resets | change detections | stuck sensors | stuck surfaces |",
             "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['fault']} | {r['plant']} | {r['estimator']} | "
                     f"{'yes' if r['survived'] else 'NO: ' + r['end_reason']} | "
                     f"{number(r['tracking_ratio'])} | {number(r['after_fault_ratio'])} | "
                     f"{number(r['recovery_s'], 1, ' s')} | {number(r['b11_within_10pct_s'], 1, ' s')} | "
                     f"{r['rejected_measurements']} | {r['missing_measurements']} | {r['estimator_resets']} | "
                     f"{r['change_detections']} | {r['stuck_detections']} | {r['stuck_surface_detections']} |")
    return "\n".join(lines)
