"""Linearising the trimmed JSBSim aircraft and discretising one axis's model."""

from __future__ import annotations

import jsbsim
import numpy as np

from flightid.aircraft.jsbsim_model import AircraftSpec, quiet_stdout
from flightid.axes import LATERAL, Axis
from flightid.errors import InputError

#: The lateral-directional states, in the paper's order, and their inputs (flightid.axes).
LATERAL_STATES = LATERAL.states
LATERAL_STATE_UNITS = LATERAL.state_units
LATERAL_INPUTS = LATERAL.inputs
LATERAL_INPUT_UNITS = LATERAL.input_units


def linearize_axis(fdm: jsbsim.FGFDMExec, spec: AircraftSpec, axis: Axis = LATERAL) -> tuple[np.ndarray, np.ndarray]:
    """Continuous model of one axis of the trimmed ``fdm``: ``dx/dt = Ac x + Bc u``.

    ``jsbsim.FGLinearization`` differentiates the full nonlinear model about the current
    state (body axes). The block of the axis's states and inputs is kept (lateral: p, r, beta,
    phi and aileron, rudder; longitudinal: V, alpha, q, theta and elevator), in SI units
    (JSBSim's airspeed is in ft/s). JSBSim's inputs are normalised commands; dividing their
    columns by the surface travel turns them into surface deflections in radians (exact for the
    bare airframe, where the surface follows the command; for the augmented airframe the column
    is the command scaled to the travel, stability loops included). A surface that moves further
    one way than the other is divided by the travel of the side its trim command is on (the
    c172p's aileron trims at +0.036, on its 15 deg side, not its 20 deg one).

    Returns
    -------
    A_continuous : (4, 4) ndarray
    B_continuous : (4, 2) ndarray
    """
    dt = fdm["simulation/dt"]
    with quiet_stdout():
        linearization = jsbsim.FGLinearization(fdm)
    # FGLinearization leaves the time step at 0 (a frozen simulation): put it back.
    fdm["simulation/dt"] = dt
    x_names, u_names = list(linearization.x_names), list(linearization.u_names)
    try:
        states = [x_names.index(name) for name in axis.linearisation_states]
        inputs = [u_names.index(name) for name in axis.linearisation_inputs]
    except ValueError as error:
        raise InputError(f"JSBSim linearisation lacks a {axis.name} state or input ({error}); "
                         f"got {x_names}, {u_names}") from None
    travel = np.array(spec.scales_at([fdm[command] for command in spec.commands]))
    to_si = np.array([factor for _, factor in axis.state_properties])
    A_continuous = np.array(linearization.system_matrix)[np.ix_(states, states)] * to_si[:, None] / to_si[None, :]
    B_continuous = np.array(linearization.input_matrix)[np.ix_(states, inputs)] * to_si[:, None] / travel
    return A_continuous, B_continuous


def linearize_lateral(fdm: jsbsim.FGFDMExec, spec: AircraftSpec) -> tuple[np.ndarray, np.ndarray]:
    """:func:`linearize_axis` on the lateral axis."""
    return linearize_axis(fdm, spec, LATERAL)


