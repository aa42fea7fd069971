"""Trimming the JSBSim aircraft wings-level at constant altitude."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import jsbsim

from flightid.aircraft.condition import FlightCondition
from flightid.aircraft.jsbsim_model import quiet_stdout, run_ic
from flightid.axes import METRES_PER_FOOT
from flightid.errors import TrimError

#: JSBSim's own integration rate for the F-16 (its default, 120 Hz).
JSBSIM_DT_S = 1.0 / 120.0

# How far from the request a "successful" trim may land before it is refused.
_MACH_TOLERANCE = 1e-3
_ALTITUDE_TOLERANCE_M = 1.0
# Earth rotation at the start latitude asks for a small bank (about 0.15 deg at Edwards).
_BANK_TOLERANCE_RAD = math.radians(1.0)


@dataclass(frozen=True)
class TrimPoint:
    """The trimmed state and controls (SI units, radians).

    Attributes
    ----------
    mach, altitude_m, true_airspeed_m_s : float
        Achieved flight condition.
    alpha_rad, theta_rad, phi_rad, beta_rad : float
        Angle of attack, pitch, bank and sideslip at trim.
    throttle, pitch_trim, elevator_rad : float
        Normalised throttle command, normalised pitch-trim command and elevator deflection.
    fuel_lb : float
        Fuel on board (frozen during flights so the trim holds).
    """

    mach: float
    altitude_m: float
    true_airspeed_m_s: float
    alpha_rad: float
    theta_rad: float
    phi_rad: float
    beta_rad: float
    throttle: float
    pitch_trim: float
    elevator_rad: float
    fuel_lb: float

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrimPoint:
        return cls(**data)


def trim(fdm: jsbsim.FGFDMExec, condition: FlightCondition) -> TrimPoint:
    """Trim ``fdm`` wings-level at constant altitude at ``condition``, landing gear up.

    JSBSim's full trim (``simulation/do_simple_trim = 1``) solves for throttle, pitch trim,
    angle of attack and the lateral controls. Fuel is frozen afterwards so that the trim holds
    for the whole run.

    Raises
    ------
    TrimError
        When JSBSim cannot trim the aircraft there, or the result is not the condition asked for.
    """
    fdm["simulation/dt"] = JSBSIM_DT_S
    fdm["ic/mach"] = condition.mach
    fdm["ic/h-sl-ft"] = condition.altitude_m / METRES_PER_FOOT
    fdm["ic/psi-true-deg"] = condition.heading_deg
    fdm["ic/lat-geod-deg"] = condition.latitude_deg
    fdm["ic/long-gc-deg"] = condition.longitude_deg
    fdm["ic/gamma-deg"] = 0.0
    run_ic(fdm)
    with quiet_stdout():
        # The model starts on the runway with the gear down: retract it before trimming.
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        fdm["propulsion/set-running"] = -1      # every engine
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as error:
            raise TrimError(
                f"JSBSim cannot trim the aircraft wings-level at {condition.label}: {error} "
                "(the condition is likely outside the flight envelope)"
            ) from None
    fdm["propulsion/fuel_freeze"] = 1
    point = read_trim_point(fdm)
    if (
        abs(point.mach - condition.mach) > _MACH_TOLERANCE
        or abs(point.altitude_m - condition.altitude_m) > _ALTITUDE_TOLERANCE_M
        or abs(point.phi_rad) > _BANK_TOLERANCE_RAD
        or not all(math.isfinite(v) for v in asdict(point).values())
    ):
        raise TrimError(
            f"JSBSim's trim at {condition.label} landed at Mach {point.mach:.3f}, "
            f"{point.altitude_m:.0f} m, bank {math.degrees(point.phi_rad):.2f} deg; expected the condition, wings level"
        )
    return point


def read_trim_point(fdm: jsbsim.FGFDMExec) -> TrimPoint:
    """The current state of ``fdm`` as a :class:`TrimPoint`."""
    return TrimPoint(
        mach=fdm["velocities/mach"],
        altitude_m=fdm["position/h-sl-meters"],
        true_airspeed_m_s=fdm["velocities/vt-fps"] * METRES_PER_FOOT,
        alpha_rad=fdm["aero/alpha-rad"],
        theta_rad=fdm["attitude/theta-rad"],
        phi_rad=fdm["attitude/phi-rad"],
        beta_rad=fdm["aero/beta-rad"],
        throttle=fdm["fcs/throttle-cmd-norm"],
        pitch_trim=fdm["fcs/pitch-trim-cmd-norm"],
        elevator_rad=fdm["fcs/elevator-pos-rad"],
        fuel_lb=fdm["propulsion/total-fuel-lbs"],
    )
