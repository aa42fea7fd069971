"""What works for each model of the jsbsim wheel: the table behind docs/aircraft.md.

Each model, at its default condition, goes as far as it can through: its surfaces (which
deflections its aerodynamics read, their travel), the bare airframe's load, the trim, the
linearisation and its modes, the central-difference check of the truth model, and a flight of the
default scenario (60 s, the default identifier) scored on its validation flights. Each model is
tried in a process of its own under a time limit, so a model that hangs or crashes JSBSim costs
only its row.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

#: How long one model may take, s (a model whose propellers add states can take minutes to linearise).
TIME_LIMIT_S = 180.0
FLIGHT_DURATION_S = 60.0


def probe(aircraft: str, *, fly: bool = True, axis: str = "lateral") -> dict:
    """One model's row on ``axis``, in this process: each stage's figures, or the first stage that
    failed and why."""
    from flightid.aircraft.catalogue import default_condition, engine_kind
    from flightid.aircraft.finite_difference import check_linearisation
    from flightid.aircraft.jsbsim_model import aircraft_spec
    from flightid.aircraft.truth_model import build_truth_model
    from flightid.errors import FlightIdError

    row: dict = {"aircraft": aircraft, "engine": engine_kind(aircraft), "axis": axis}
    stage = "surfaces"
    try:
        spec = aircraft_spec(aircraft, "bare", axis)
        condition = default_condition(aircraft)
        row["condition"] = condition.label
        row["travel_deg"] = [round(math.degrees(v), 1) for v in spec.limits_rad]
        stage = "trim and linearisation"
        truth = build_truth_model(condition=condition, aircraft=aircraft, axis=axis)
        row["modes"] = {name: mode.describe() for name, mode in truth.modes().items()}
        row["true_airspeed_m_s"] = round(truth.trim.true_airspeed_m_s, 1)
        stage = "central-difference check"
        check = check_linearisation(truth)
        row["finite_difference"] = (check.A_difference, check.B_difference, check.identified_rows_difference)
        if fly:
            stage = "flight"
            row["flight"] = _fly(aircraft, axis)
        row["stage"] = "done"
    except FlightIdError as error:
        row["stage"], row["error"] = stage, str(error)
    except Exception as error:  # JSBSim's own exceptions: the row says which stage met it
        row["stage"], row["error"] = stage, f"{type(error).__name__}: {str(error).strip()}"
    return row


def _fly(aircraft: str, axis: str) -> dict:
    from flightid.evidence.evaluation import evaluation_of
    from flightid.evidence.predictions import predict
    from flightid.testbed.loop import run_scenario
    from flightid.testbed.scenario import Scenario

    result = run_scenario(Scenario().replace(flight={"aircraft": aircraft, "axis": axis,
                                                     "duration_s": FLIGHT_DURATION_S}))
    flight = {"completed": result.completed, "end_reason": result.end_reason,
              "tracking": result.summary()["tracking"]["relative_rms_error_after_15s"]}
    if result.completed and result.identified_any:
        scored = evaluation_of(result)
        flight["worst_sensitive_error"] = float(scored.worst_sensitive(scored.relative_error())[-1])
        flight["fit_minus_trim"] = prediction_margins(predict(result, ceilings=False))
    return flight


def prediction_margins(prediction) -> dict[str, list[float]]:
    """The final model's fit minus the trim model's, points, on the three states that are not
    kinematic (p, r, beta; V, alpha, q), per validation group."""
    margin = prediction.margin()[-1]
    return {group: [round(float(v), 1) for v in margin[g, :3]] for g, group in enumerate(prediction.groups)}


def probe_in_a_process(aircraft: str, *, fly: bool = True, axis: str = "lateral",
                       time_limit_s: float = TIME_LIMIT_S) -> dict:
    """:func:`probe` in a fresh Python process, stopped after ``time_limit_s``."""
    command = ([sys.executable, "-m", "flightid.evidence.aircraft_table", aircraft, axis]
               + ([] if fly else ["--no-flight"]))
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=time_limit_s)
    except subprocess.TimeoutExpired:
        return {"aircraft": aircraft, "stage": "time limit", "error": f"not done in {time_limit_s:g} s"}
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"aircraft": aircraft, "stage": "crashed", "error": f"exit {done.returncode}: {last}"}
    return json.loads(lines[-1])


def probe_all(names, *, fly: bool = True, axis: str = "lateral", workers: int = 2, on_row=None) -> list[dict]:
    """Every named model's row on ``axis``, ``workers`` at a time, in the order of ``names``."""
    with ThreadPoolExecutor(max(1, workers)) as pool:
        futures = [pool.submit(probe_in_a_process, name, fly=fly, axis=axis) for name in names]
        rows = []
        for future in futures:
            rows.append(future.result())
            if on_row is not None:
                on_row(rows[-1])
    return rows


def _points(values) -> str:
    return "/".join(f"{v:+.1f}" for v in values)


def markdown_table(rows: list[dict], *, axis: str = "lateral") -> str:
    """The rows as the table of docs/aircraft.md."""
    from flightid.axes import axis_named

    modes, check, states = (("roll, spiral, Dutch roll", "truth model vs central differences", "p/r/beta")
                            if axis == "lateral" else
                            ("short period, phugoid", "truth model vs JSBSim's linearisation", "V/alpha/q"))
    identified = ", ".join(axis_named(axis).identified_rows)
    lines = [f"| model | engines | default condition | trims and linearises | {modes} | "
             f"{check} (A, B; the {identified} rows) | flies 60 s: tracking, worst sensitive error | "
             f"fit minus trim, regime / other ({states}) |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        cells = [row["aircraft"], row.get("engine", ""), row.get("condition", "")]
        modes = row.get("modes")
        cells.append("yes" if modes else f"no ({row['stage']}: {row.get('error', '')})".replace("|", "/"))
        cells.append("; ".join(_short_mode(text) for text in modes.values()) if modes else "")
        fd = row.get("finite_difference")
        cells.append(f"{fd[0]:.0e}, {fd[1]:.0e}; {fd[2]:.0e}" if fd else "")
        flight = row.get("flight")
        if flight is None:
            cells += ["", ""]
        elif not flight["completed"]:
            cells += [f"no: {flight['end_reason']}", ""]
        else:
            worst = flight.get("worst_sensitive_error")
            cells.append(f"{flight['tracking']:.3f}, {100 * worst:.1f} %" if worst is not None else
                         f"{flight['tracking']:.3f}")
            margins = flight.get("fit_minus_trim", {})
            cells.append(" / ".join(_points(margins[g]) for g in ("regime", "other") if g in margins))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _short_mode(text: str) -> str:
    """``"roll subsidence -1.4 1/s time constant 0.69 s level 1"`` -> the figure that names it."""
    for key in ("time constant", "frequency"):
        if key in text:
            return text[text.index(key):].split("   ")[0].replace("time constant ", "").strip()
    return text.split("   ")[0]


if __name__ == "__main__":
    print(json.dumps(probe(sys.argv[1], axis=sys.argv[2], fly="--no-flight" not in sys.argv)))
