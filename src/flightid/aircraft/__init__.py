"""The aircraft: the JSBSim models of the wheel, flight conditions, trim, linearisation and the truth model.

Names are imported from their modules on first use (:mod:`flightid.exports`).
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "catalogue": ("default_condition", "wheel_aircraft"),
    "condition": ("FC2", "FlightCondition"),
    "jsbsim_model": ("AIRFRAMES", "AircraftSpec", "aircraft_spec", "load_aircraft"),
    "linearize": ("LATERAL_INPUTS", "LATERAL_STATES", "linearize_axis", "linearize_lateral"),
    "flightid.sampling": ("discretize",),
    "trim": ("TrimPoint",),
    "truth_model": ("TruthModel", "build_truth_model"),
})
