"""An independent check of the truth model: central differences of the aircraft's own derivatives.

``jsbsim.FGLinearization`` perturbs JSBSim's state vector and runs its models. This check goes
the other way in: it writes the trimmed state into JSBSim's initial condition, moves one state
of the axis (or one input command) by a small step either way, lets ``run_ic`` evaluate the
models once without advancing time, and reads the derivatives JSBSim reports. Lateral: the roll
and yaw accelerations, the sideslip rate and the bank rate from the kinematics,

    phidot = p + tan(theta) (q sin(phi) + r cos(phi));

longitudinal: the airspeed's rate from the body accelerations, ``Vdot = (u udot + v vdot + w
wdot) / V``, the angle of attack's rate, the pitch acceleration and the pitch rate from the
kinematics, ``thetadot = q cos(phi) - r sin(phi)``.

The two linearisations share only the aircraft model: their steps, their state parametrisation
(the initial condition's angles against the state vector's velocities) and their differences
are their own.

JSBSim computes the angle-of-attack rate from the accelerations of the evaluation before, and
models with an alpha-dot term in their aerodynamics (the c172p's lift and pitching moment) read
that rate: one ``run_ic`` after a change of state is a step of an algebraic loop, not its
solution. Each evaluation therefore repeats ``run_ic`` until the rates stop changing (two or
three passes). With one pass the F-16's alpha-alpha entry came out 7 % off (-1.682 against
-1.567 1/s, which JSBSim's linearisation and the flown response both give).
"""

from __future__ import annotations

import math

import jsbsim
import numpy as np

from flightid.aircraft.jsbsim_model import AircraftSpec, aircraft_spec, load_aircraft, run_ic
from flightid.aircraft.linearize import linearize_axis
from flightid.aircraft.trim import trim
from flightid.axes import METRES_PER_FOOT, axis_named

#: Initial-condition property and the flight property it starts from.
_STATE_IC = {
    "ic/vt-fps": "velocities/vt-fps", "ic/alpha-rad": "aero/alpha-rad", "ic/beta-rad": "aero/beta-rad",
    "ic/theta-rad": "attitude/theta-rad", "ic/phi-rad": "attitude/phi-rad", "ic/psi-true-rad": "attitude/psi-rad",
    "ic/p-rad_sec": "velocities/p-rad_sec", "ic/q-rad_sec": "velocities/q-rad_sec",
    "ic/r-rad_sec": "velocities/r-rad_sec", "ic/h-sl-ft": "position/h-sl-ft",
}
#: Each axis's states, in the truth model's order, as initial-condition properties, and each
#: one's factor from the property's unit to the model's (the airspeed's ft/s to m/s).
_AXIS_IC = {
    "lateral": (("ic/p-rad_sec", 1.0), ("ic/r-rad_sec", 1.0), ("ic/beta-rad", 1.0), ("ic/phi-rad", 1.0)),
    "longitudinal": (("ic/vt-fps", METRES_PER_FOOT), ("ic/alpha-rad", 1.0), ("ic/q-rad_sec", 1.0),
                     ("ic/theta-rad", 1.0)),
}

#: ``run_ic`` passes at most, per evaluation, while the rates settle (module docstring).
MAX_IC_PASSES = 10
#: An entry counts as negligible below this fraction of its matrix's largest entry.
NEGLIGIBLE_FRACTION = 1e-3


def finite_difference_axis(fdm: jsbsim.FGFDMExec, spec: AircraftSpec, *, state_step: float = 1e-4,
                           command_step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of the trimmed ``fdm`` on the axis of ``spec`` by central differences
    (module docstring).

    ``state_step`` is in rad/s and rad (the airspeed's: that fraction of it); ``command_step`` in
    normalised command, each column divided by the change of the input that JSBSim reports
    between the two steps, so that B is per radian of deflection whatever the scale between. The
    aircraft is left at its trim point.
    """
    trimmed = {ic: fdm[prop] for ic, prop in _STATE_IC.items()}
    commands = {command: fdm[command] for command in spec.commands}
    states = _AXIS_IC[spec.axis]
    rates = _lateral_rates if spec.axis == "lateral" else _longitudinal_rates

    def derivative(state: dict | None = None, command: dict | None = None) -> np.ndarray:
        for name, value in trimmed.items():
            fdm[name] = value + (state or {}).get(name, 0.0)
        for name, value in commands.items():
            fdm[name] = value + (command or {}).get(name, 0.0)
        run_ic(fdm)
        settled = rates(fdm)
        for _ in range(MAX_IC_PASSES - 1):
            run_ic(fdm)
            previous, settled = settled, rates(fdm)
            if np.array_equal(settled, previous):
                break
        return settled

    columns = []
    for name, factor in states:
        step = state_step * (trimmed[name] if name == "ic/vt-fps" else 1.0)
        columns.append((derivative({name: step}) - derivative({name: -step})) / (2 * step * factor))
    A = np.column_stack(columns)
    columns = []
    for name, position in zip(spec.commands, spec.surface_positions, strict=True):
        up = derivative(command={name: command_step})
        deflected_up = fdm[position]                          # (derivative leaves the aircraft there)
        down = derivative(command={name: -command_step})
        columns.append((up - down) / (deflected_up - fdm[position]))
    B = np.column_stack(columns)
    derivative()
    return A, B


def _lateral_rates(fdm: jsbsim.FGFDMExec) -> np.ndarray:
    phi, theta = fdm["attitude/phi-rad"], fdm["attitude/theta-rad"]
    bank_rate = fdm["velocities/p-rad_sec"] + math.tan(theta) * (
        fdm["velocities/q-rad_sec"] * math.sin(phi) + fdm["velocities/r-rad_sec"] * math.cos(phi))
    return np.array([fdm["accelerations/pdot-rad_sec2"], fdm["accelerations/rdot-rad_sec2"],
                     fdm["aero/betadot-rad_sec"], bank_rate])


def _longitudinal_rates(fdm: jsbsim.FGFDMExec) -> np.ndarray:
    phi = fdm["attitude/phi-rad"]
    u, v, w = (fdm[f"velocities/{axis}-aero-fps"] for axis in "uvw")
    udot, vdot, wdot = (fdm[f"accelerations/{axis}dot-ft_sec2"] for axis in "uvw")
    airspeed_rate = (u * udot + v * vdot + w * wdot) / math.sqrt(u * u + v * v + w * w) * METRES_PER_FOOT
    pitch_rate = fdm["velocities/q-rad_sec"] * math.cos(phi) - fdm["velocities/r-rad_sec"] * math.sin(phi)
    return np.array([airspeed_rate, fdm["aero/alphadot-rad_sec"], fdm["accelerations/qdot-rad_sec2"], pitch_rate])


def largest_relative_difference(estimate: np.ndarray, reference: np.ndarray) -> float:
    """The largest |estimate - reference| / |reference| over the reference's non-negligible entries
    (at least :data:`NEGLIGIBLE_FRACTION` of its largest)."""
    reference = np.asarray(reference, float)
    kept = np.abs(reference) >= NEGLIGIBLE_FRACTION * np.abs(reference).max()
    return float(np.max(np.abs(np.asarray(estimate)[kept] - reference[kept]) / np.abs(reference[kept])))


def other_linearisation(truth) -> tuple[np.ndarray, np.ndarray]:
    """The continuous (A, B) of a truth model's aircraft, trimmed afresh at its condition, by the
    other linearisation: the central differences for a lateral truth model (JSBSim's
    linearisation), JSBSim's linearisation for a longitudinal one (the central differences)."""
    fdm = load_aircraft(truth.aircraft, truth.airframe, axis=truth.axis)
    trim(fdm, truth.condition)
    spec = aircraft_spec(truth.aircraft, truth.airframe, truth.axis)
    if truth.axis == "longitudinal":
        return linearize_axis(fdm, spec, axis_named(truth.axis))
    return finite_difference_axis(fdm, spec)


def finite_difference_check(truth) -> tuple[float, float]:
    """How far a truth model's continuous A and B lie from :func:`other_linearisation`: the largest
    relative difference on each one's non-negligible entries (:func:`largest_relative_difference`)."""
    A, B = other_linearisation(truth)
    return (largest_relative_difference(A, truth.A_continuous), largest_relative_difference(B, truth.B_continuous))


def check_report(truth) -> str:
    """:func:`finite_difference_check` in words, with the entry of [A B] where the two differ most
    and the difference on the rows identified by default (lateral p and beta, longitudinal alpha
    and q: the rows whose figures the loop reports)."""
    A, B = other_linearisation(truth)
    other = ("the central differences of the aircraft's own derivatives" if truth.axis == "lateral" else
             "JSBSim's linearisation (the model is the central differences)")
    model, check = np.hstack([truth.A_continuous, truth.B_continuous]), np.hstack([A, B])
    kept = np.abs(model) >= NEGLIGIBLE_FRACTION * np.abs(model).max()
    relative = np.where(kept, np.abs(check - model) / np.where(kept, np.abs(model), 1.0), 0.0)
    i, j = np.unravel_index(np.argmax(relative), relative.shape)
    columns = [*truth.state_names, *truth.input_names]
    rows = [truth.state_names.index(name) for name in axis_named(truth.axis).identified_rows]
    return (f"checked against {other}: largest relative difference "
            f"{largest_relative_difference(A, truth.A_continuous):.1e} on A, "
            f"{largest_relative_difference(B, truth.B_continuous):.1e} on B (entries above "
            f"{NEGLIGIBLE_FRACTION:g} of the largest); most in row {truth.state_names[i]}, column {columns[j]} "
            f"({model[i, j]:.4g} against {check[i, j]:.4g}); on the identified rows "
            f"({', '.join(truth.state_names[r] for r in rows)}) "
            f"{largest_relative_difference(check[rows], model[rows]):.1e}")
