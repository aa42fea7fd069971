"""The two axes flightid flies, and what each one's model holds.

- **lateral** (the paper's): roll rate ``p``, yaw rate ``r``, sideslip ``beta``, bank ``phi``;
  inputs the aileron and rudder deflections. The longitudinal motion is held at trim inside
  JSBSim (an altitude hold on the elevator, a Mach hold on the throttle).
- **longitudinal**: true airspeed ``V``, angle of attack ``alpha``, pitch rate ``q``, pitch
  ``theta``; input the elevator deflection. The throttle stays at trim: it acts through engine
  states (a propeller's speed, a turbine's spool) that a four-state model does not have, so its
  column of B is next to nothing where the engine answers late (the c172p's: none at all in the
  central differences) and the model-following law cannot invert it. The lateral motion is held
  wings level with the sideslip at trim inside JSBSim, by a state feedback designed on the
  aircraft's own lateral model.

Each axis has one kinematic state, an integral of the rates that no input drives (the bank,
the pitch), and a default pair of identified rows: the fast mode's (p and beta, the roll and the
Dutch roll; alpha and q, the short period), the rows whose parameters the designed excitation
makes informative within a minute. The slow rows (spiral, phugoid) stay the start model's.

One module for what the aircraft, the control and the testbed each need to know of an axis;
it knows nothing of JSBSim beyond the names JSBSim gives the states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightid.errors import InputError

METRES_PER_FOOT = 0.3048

#: Display unit -> factor to SI (rad, rad/s, m/s).
_TO_SI = {"deg": math.pi / 180.0, "deg/s": math.pi / 180.0, "m/s": 1.0}


@dataclass(frozen=True)
class Axis:
    """One axis's model: its states and inputs, their units, and the defaults a flight of it takes.

    Attributes
    ----------
    name : str
    states, inputs : tuple of str
        In the model's order.
    state_units, input_units : tuple of str
        SI units of the model (rad/s, rad, m/s; rad for a surface).
    state_display_units, input_display_units : tuple of str
        The units a scenario and a report use (deg/s, deg, m/s; deg).
    kinematic_state : str
        The state no input drives directly (its row of the continuous B is zero).
    tracked_state : str
        The state whose following of the reference model a run's tracking ratio measures.
    range_state : tuple of (str, str)
        The state whose size says how far a flight strayed from the linear model's range, and the
        word a report gives it ("sideslip"; "alpha").
    identified_rows : tuple of str
        The rows of [A B] identified by default.
    noise_std : tuple of float
        The sensors' default noise, one standard deviation per state, display units.
    excitation_peaks : tuple of float or None
        The designed excitation's default peak per input, display units; None: fitted to each
        aircraft (``flightid.testbed.parts.flown_excitation``).
    pilot_amplitudes : tuple of float
        The pilot's square waves' default amplitude per input, display units.
    doublet_amplitudes : tuple of float
        The amplitudes (display units) ``flightid validate`` flies its doublets at by default: small,
        the designed excitation's size, large.
    coordinated_state_weight : tuple of float
        Diagonal of the reference model's LQR state weight (SI units).
    following_error_scale : tuple of float
        The largest following error the adaptive law takes as acceptable per state (SI units):
        its LQR state weight is Bryson's rule on them.
    adaptation_start_s : float
        The loop flies the start model's gains until then, the identifier learning meanwhile.
    linearisation_states, linearisation_inputs : tuple of str
        The names JSBSim's linearisation gives the states and inputs.
    state_properties : tuple of (str, float)
        The JSBSim property of each state and its factor to the SI unit.
    """

    name: str
    states: tuple[str, ...]
    state_units: tuple[str, ...]
    state_display_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    input_display_units: tuple[str, ...]
    kinematic_state: str
    tracked_state: str
    range_state: tuple[str, str]
    identified_rows: tuple[str, ...]
    noise_std: tuple[float, ...]
    excitation_peaks: tuple[float, ...] | None
    pilot_amplitudes: tuple[float, ...]
    doublet_amplitudes: tuple[float, ...]
    coordinated_state_weight: tuple[float, ...]
    following_error_scale: tuple[float, ...]
    adaptation_start_s: float
    linearisation_states: tuple[str, ...]
    linearisation_inputs: tuple[str, ...]
    state_properties: tuple[tuple[str, float], ...]

    @property
    def state_to_si(self) -> tuple[float, ...]:
        """Factor from each state's display unit to its SI unit."""
        return tuple(_TO_SI[unit] for unit in self.state_display_units)

    @property
    def kinematic_index(self) -> int:
        return self.states.index(self.kinematic_state)

    def describe_states(self) -> str:
        """The states and their display units, e.g. ``"p, r deg/s; beta, phi deg"``."""
        groups: list[tuple[str, list[str]]] = []
        for state, unit in zip(self.states, self.state_display_units, strict=True):
            if groups and groups[-1][0] == unit:
                groups[-1][1].append(state)
            else:
                groups.append((unit, [state]))
        return "; ".join(f"{', '.join(names)} {unit}" for unit, names in groups)

    def describe_values(self, values, *, digits: int = 2) -> str:
        """Values, one per input, with their display units and names: ``"6.88, 8.42 deg (aileron,
        rudder)"``, or ``"2.44 deg (elevator)"``."""
        units = self.input_display_units
        numbers = [f"{value:.{digits}f}" for value in values]
        if len(set(units)) == 1:
            return f"{', '.join(numbers)} {units[0]} ({', '.join(self.inputs)})"
        return f"{', '.join(f'{n} {u}' for n, u in zip(numbers, units, strict=True))} ({', '.join(self.inputs)})"


LATERAL = Axis(
    name="lateral",
    states=("p", "r", "beta", "phi"),
    state_units=("rad/s", "rad/s", "rad", "rad"),
    state_display_units=("deg/s", "deg/s", "deg", "deg"),
    inputs=("aileron", "rudder"),
    input_units=("rad", "rad"),
    input_display_units=("deg", "deg"),
    kinematic_state="phi",
    tracked_state="p",
    range_state=("beta", "sideslip"),
    identified_rows=("p", "beta"),
    noise_std=(2.0, 1.0, 0.5, 1.0),
    excitation_peaks=(3.0, 15.0),
    pilot_amplitudes=(5.0, 0.0),
    doublet_amplitudes=(1.0, 5.0, 15.0),
    # Sideslip and yaw rate cost most (a coordinated roll), roll rate and bank little.
    coordinated_state_weight=(1.0, 10.0, 100.0, 1.0),
    # 10 deg/s, 5 deg/s, 2 deg, 10 deg
    following_error_scale=tuple(math.radians(v) for v in (10.0, 5.0, 2.0, 10.0)),
    adaptation_start_s=0.0,
    linearisation_states=("P", "R", "Beta", "Phi"),
    linearisation_inputs=("DaCmd", "DrCmd"),
    state_properties=(("velocities/p-rad_sec", 1.0), ("velocities/r-rad_sec", 1.0), ("aero/beta-rad", 1.0),
                      ("attitude/phi-rad", 1.0)),
)

LONGITUDINAL = Axis(
    name="longitudinal",
    states=("V", "alpha", "q", "theta"),
    state_units=("m/s", "rad", "rad/s", "rad"),
    state_display_units=("m/s", "deg", "deg/s", "deg"),
    inputs=("elevator",),
    input_units=("rad",),
    input_display_units=("deg",),
    kinematic_state="theta",
    tracked_state="q",
    range_state=("alpha", "alpha"),
    identified_rows=("alpha", "q"),
    # An air-data boom and an attitude and heading reference: 0.3 m/s, 0.2 deg, 0.5 deg/s, 0.3 deg
    # (the paper's lateral noise, 0.5 deg of sideslip against a few degrees flown, would bury the
    # degree of angle of attack a cruise manoeuvre moves).
    noise_std=(0.3, 0.2, 0.5, 0.3),
    excitation_peaks=None,
    pilot_amplitudes=(0.5,),
    doublet_amplitudes=(0.5, 2.0, 5.0),
    # Angle of attack and pitch rate cost most (a crisp, damped short period), the speed enough to
    # damp the phugoid (1 m/s weighs as 0.03 rad of alpha), the pitch little.
    coordinated_state_weight=(1e-3, 1.0, 1.0, 0.1),
    # 5 m/s (the speed is left to the phugoid and the elevator), 2 deg, 5 deg/s, 5 deg
    following_error_scale=(5.0, *(math.radians(v) for v in (2.0, 5.0, 5.0))),
    # The elevator of a bare fighter is strong and its pitch fast: gains designed on the first second
    # of estimates (a22 of the F-16 at -0.2 against 0.54) asked 20 deg of elevator, and 1 flight in 8
    # departed within 5 s; flying the start model's gains for 5 s, none of 8 did.
    adaptation_start_s=5.0,
    linearisation_states=("Vt", "Alpha", "Q", "Theta"),
    linearisation_inputs=("DeCmd",),
    state_properties=(("velocities/vt-fps", METRES_PER_FOOT), ("aero/alpha-rad", 1.0), ("velocities/q-rad_sec", 1.0),
                      ("attitude/theta-rad", 1.0)),
)

AXES = {axis.name: axis for axis in (LATERAL, LONGITUDINAL)}

#: What the tracked and the kinematic state of each axis are called in reports and figures.
STATE_WORDS = {"p": "roll rate", "phi": "bank", "q": "pitch rate", "theta": "pitch"}


def axis_named(name: str) -> Axis:
    """The axis called ``name``, or one error line naming the choices."""
    try:
        return AXES[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown axis {name!r}; expected one of: {', '.join(AXES)}") from None


def axis_of_states(states) -> Axis:
    """The axis whose states are ``states`` (a model read from a file), or one error line."""
    for axis in AXES.values():
        if tuple(states) == axis.states:
            return axis
    raise InputError(f"states {list(states)} are not those of an axis; expected "
                     + " or ".join(str(list(axis.states)) for axis in AXES.values()))
