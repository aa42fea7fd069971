"""An independent check of the truth model: central differences of the aircraft's own derivatives.

``jsbsim.FGLinearization`` perturbs JSBSim's state vector and runs its models. This check goes
the other way in: it writes the trimmed state into JSBSim's initial condition, moves one state
of the axis (or one input command) by a small step either way, lets ``run_ic`` evaluate the
models without advancing time, and reads the derivatives JSBSim reports. Lateral: the roll
and yaw accelerations, the sideslip rate and the bank rate from the kinematics,

    phidot = p + tan(theta) (q sin(phi) + r cos(phi));

longitudinal: the airspeed's rate from the body accelerations, ``Vdot = (u udot + v vdot + w
wdot) / V``, the angle of attack's rate, the pitch acceleration and the pitch rate from the
kinematics, ``thetadot = q cos(phi) - r sin(phi)``.

The two linearisations share only the aircraft model: their steps, their state parametrisation
(the initial condition's angles against the state vector's velocities) and their differences
are their own.

JSBSim reports the angle-of-attack rate (``aero/alphadot-rad_sec``) from the accelerations of
the evaluation before, so after one ``run_ic`` at a new state it is stale; and a model with an
alpha-dot term in its aerodynamics (the c172p's lift and pitching moment) computes its forces
with that stale rate, one step of an algebraic loop. Each evaluation therefore repeats
``run_ic`` until the rates stop changing (two or three passes). With one pass the F-16's
alpha-alpha entry came out 7 % off (-1.682 against -1.567 1/s, which JSBSim's linearisation and
the flown response both give) and the c172p's elevator column 2 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def relative_differences(estimate: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|estimate - reference| / |reference| entry by entry, 0 on the reference's negligible entries
    (below :data:`NEGLIGIBLE_FRACTION` of its largest)."""
    reference = np.asarray(reference, float)
    kept = np.abs(reference) >= NEGLIGIBLE_FRACTION * np.abs(reference).max()
    return np.where(kept, np.abs(np.asarray(estimate, float) - reference) / np.where(kept, np.abs(reference), 1.0),
                    0.0)


def largest_relative_difference(estimate: np.ndarray, reference: np.ndarray) -> float:
    """The largest of :func:`relative_differences`."""
    return float(np.max(relative_differences(estimate, reference)))


def other_linearisation(truth) -> tuple[np.ndarray, np.ndarray]:
    """The continuous (A, B) of a truth model's aircraft by the other linearisation.

    Parameters
    ----------
    truth : TruthModel

    Returns
    -------
    A, B : ndarray
        Of the aircraft trimmed afresh at the model's condition: the central differences for a
        lateral truth model (JSBSim's linearisation), JSBSim's linearisation for a longitudinal
        one (the central differences).
    """
    fdm = load_aircraft(truth.aircraft, truth.airframe, axis=truth.axis)
    trim(fdm, truth.condition)
    spec = aircraft_spec(truth.aircraft, truth.airframe, truth.axis)
    if truth.axis == "longitudinal":
        return linearize_axis(fdm, spec, axis_named(truth.axis))
    return finite_difference_axis(fdm, spec)


@dataclass(frozen=True)
class LinearisationCheck:
    """How far a truth model lies from :func:`other_linearisation` (see :func:`check_linearisation`)."""

    other: str
    A_difference: float
    B_difference: float
    identified_rows: tuple[str, ...]
    identified_rows_difference: float
    worst_entry: tuple[str, str]
    worst_values: tuple[float, float]

    def __str__(self) -> str:
        (row, column), (model, other) = self.worst_entry, self.worst_values
        return (f"checked against {self.other}: largest relative difference {self.A_difference:.1e} on A, "
                f"{self.B_difference:.1e} on B (entries above {NEGLIGIBLE_FRACTION:g} of each one's largest); "
                f"most in row {row}, column {column} ({model:.4g} against {other:.4g}); on the identified rows "
                f"({', '.join(self.identified_rows)}) {self.identified_rows_difference:.1e}")


def check_linearisation(truth) -> LinearisationCheck:
    """Check a truth model against :func:`other_linearisation`.

    Parameters
    ----------
    truth : TruthModel

    Returns
    -------
    LinearisationCheck
        The largest relative difference on A and on B (:func:`largest_relative_difference`), the
        entry of [A B] where it is largest with both values, and the largest on the rows
        identified by default (lateral p and beta, longitudinal alpha and q: the rows whose
        figures the loop reports).
    """
    A, B = other_linearisation(truth)
    relative = np.hstack([relative_differences(A, truth.A_continuous), relative_differences(B, truth.B_continuous)])
    model, other = np.hstack([truth.A_continuous, truth.B_continuous]), np.hstack([A, B])
    i, j = np.unravel_index(np.argmax(relative), relative.shape)
    identified = axis_named(truth.axis).identified_rows
    rows = [truth.state_names.index(name) for name in identified]
    n = len(truth.state_names)
    return LinearisationCheck(
        other=("the central differences of the aircraft's own derivatives" if truth.axis == "lateral" else
               "JSBSim's linearisation (the model is the central differences)"),
        A_difference=float(relative[:, :n].max()), B_difference=float(relative[:, n:].max()),
        identified_rows=tuple(identified), identified_rows_difference=float(relative[rows].max()),
        worst_entry=(truth.state_names[i], [*truth.state_names, *truth.input_names][j]),
        worst_values=(float(model[i, j]), float(other[i, j])))
