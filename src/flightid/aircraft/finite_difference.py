"""An independent check of the truth model: central differences of the aircraft's own derivatives.

``jsbsim.FGLinearization`` perturbs JSBSim's state vector and runs its models. This check goes
the other way in: it writes the trimmed state into JSBSim's initial condition, moves one of
p, r, beta, phi (or one surface command) by a small step either way, lets ``run_ic`` evaluate
the models once without advancing time, and reads the derivatives JSBSim reports (roll and yaw
accelerations, the sideslip rate) and the bank rate from the kinematics,

    phidot = p + tan(theta) (q sin(phi) + r cos(phi)).

The two linearisations share only the aircraft model: their steps, their state parametrisation
(the initial condition's angles against the state vector's velocities) and their differences
are their own.
"""

from __future__ import annotations

import math

import jsbsim
import numpy as np

from flightid.aircraft.jsbsim_model import AircraftSpec, aircraft_spec, load_aircraft, run_ic
from flightid.aircraft.trim import trim

#: Initial-condition property and the flight property it starts from.
_STATE_IC = {
    "ic/vt-fps": "velocities/vt-fps", "ic/alpha-rad": "aero/alpha-rad", "ic/beta-rad": "aero/beta-rad",
    "ic/theta-rad": "attitude/theta-rad", "ic/phi-rad": "attitude/phi-rad", "ic/psi-true-rad": "attitude/psi-rad",
    "ic/p-rad_sec": "velocities/p-rad_sec", "ic/q-rad_sec": "velocities/q-rad_sec",
    "ic/r-rad_sec": "velocities/r-rad_sec", "ic/h-sl-ft": "position/h-sl-ft",
}
#: The lateral states, in the truth model's order, as initial-condition properties.
_LATERAL_IC = ("ic/p-rad_sec", "ic/r-rad_sec", "ic/beta-rad", "ic/phi-rad")

#: An entry counts as negligible below this fraction of its matrix's largest entry.
NEGLIGIBLE_FRACTION = 1e-3


def finite_difference_lateral(fdm: jsbsim.FGFDMExec, spec: AircraftSpec, *, state_step: float = 1e-4,
                              command_step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Continuous lateral (A, B) of the trimmed ``fdm`` by central differences (module docstring).

    ``state_step`` is in rad/s and rad; ``command_step`` in normalised command, each column
    divided by the change of the surface's deflection that JSBSim reports between the two
    steps, so that B is per radian of deflection whatever the scale between. The aircraft is
    left at its trim point.
    """
    trimmed = {ic: fdm[prop] for ic, prop in _STATE_IC.items()}
    commands = {command: fdm[command] for command in spec.commands}

    def derivative(state: dict | None = None, command: dict | None = None) -> np.ndarray:
        for name, value in trimmed.items():
            fdm[name] = value + (state or {}).get(name, 0.0)
        for name, value in commands.items():
            fdm[name] = value + (command or {}).get(name, 0.0)
        run_ic(fdm)
        phi, theta = fdm["attitude/phi-rad"], fdm["attitude/theta-rad"]
        bank_rate = fdm["velocities/p-rad_sec"] + math.tan(theta) * (
            fdm["velocities/q-rad_sec"] * math.sin(phi) + fdm["velocities/r-rad_sec"] * math.cos(phi))
        return np.array([fdm["accelerations/pdot-rad_sec2"], fdm["accelerations/rdot-rad_sec2"],
                         fdm["aero/betadot-rad_sec"], bank_rate])

    A = np.column_stack([(derivative({name: state_step}) - derivative({name: -state_step})) / (2 * state_step)
                         for name in _LATERAL_IC])
    columns = []
    for name, position in zip(spec.commands, spec.surface_positions, strict=True):
        up = derivative(command={name: command_step})
        deflected_up = fdm[position]                          # (derivative leaves the aircraft there)
        down = derivative(command={name: -command_step})
        columns.append((up - down) / (deflected_up - fdm[position]))
    B = np.column_stack(columns)
    derivative()
    return A, B


def largest_relative_difference(estimate: np.ndarray, reference: np.ndarray) -> float:
    """The largest |estimate - reference| / |reference| over the reference's non-negligible entries
    (at least :data:`NEGLIGIBLE_FRACTION` of its largest)."""
    reference = np.asarray(reference, float)
    kept = np.abs(reference) >= NEGLIGIBLE_FRACTION * np.abs(reference).max()
    return float(np.max(np.abs(np.asarray(estimate)[kept] - reference[kept]) / np.abs(reference[kept])))


def finite_difference_check(truth) -> tuple[float, float]:
    """How far a truth model's continuous A and B lie from the central differences of its aircraft,
    trimmed afresh at its condition: the largest relative difference on each one's non-negligible
    entries (:func:`largest_relative_difference`)."""
    fdm = load_aircraft(truth.aircraft, truth.airframe)
    trim(fdm, truth.condition)
    A, B = finite_difference_lateral(fdm, aircraft_spec(truth.aircraft, truth.airframe))
    return (largest_relative_difference(A, truth.A_continuous), largest_relative_difference(B, truth.B_continuous))
