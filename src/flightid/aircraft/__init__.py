"""The aircraft: the JSBSim F-16, flight conditions, trim, linearisation and the truth model."""

from flightid.aircraft.condition import FC2, FlightCondition
from flightid.aircraft.jsbsim_model import AIRFRAMES, SUPPORTED_AIRCRAFT, AircraftSpec, aircraft_spec, load_aircraft
from flightid.aircraft.linearize import LATERAL_INPUTS, LATERAL_STATES, discretize, linearize_lateral
from flightid.aircraft.modes import Mode, lateral_modes
from flightid.aircraft.trim import TrimPoint, trim
from flightid.aircraft.truth_model import TruthModel, build_truth_model

__all__ = [
    "AIRFRAMES", "FC2", "LATERAL_INPUTS", "LATERAL_STATES", "SUPPORTED_AIRCRAFT", "AircraftSpec",
    "FlightCondition", "Mode", "TrimPoint", "TruthModel", "aircraft_spec", "build_truth_model",
    "discretize", "lateral_modes", "linearize_lateral", "load_aircraft", "trim",
]
