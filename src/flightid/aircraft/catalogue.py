"""The aircraft the ``jsbsim`` wheel ships: their names, their engines and where each is flown by default.

A model is any folder ``aircraft/NAME`` of the installed package holding ``NAME.xml``. Its
default flight condition is its own entry in :data:`AIRCRAFT_CONDITIONS` (a cruise inside the
linear model's range, checked to trim) or else that of its engines' type
(:data:`ENGINE_CONDITIONS`): a piston single at 50 m/s low down, a jet at Mach 0.6 at 6000 m.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import jsbsim

from flightid.aircraft.condition import FC2, FlightCondition
from flightid.errors import InputError

#: A default condition per engine type, (Mach, altitude m): what such aircraft cruise at.
ENGINE_CONDITIONS = {
    "piston": (0.15, 1000.0),
    "turboprop": (0.35, 4000.0),
    "turbine": (0.6, 6000.0),
    "rocket": (0.8, 10000.0),
    "electric": (0.1, 500.0),
    "none": (0.1, 1000.0),
}

#: Aircraft whose type's condition does not suit them (or, for the F-16, the paper's FC2): each one
#: a condition where the full trim succeeds and the lateral modes are the usual three.
AIRCRAFT_CONDITIONS = {
    "f16": (FC2.mach, FC2.altitude_m),
    "737": (0.7, 7000.0),
    "global5000": (0.7, 9000.0),
    "T37": (0.35, 3000.0),
    "t6texan2": (0.35, 3000.0),
    "J3Cub": (0.1, 500.0),
    "Camel": (0.1, 1500.0),
    "C130": (0.15, 1000.0),
    "DHC6": (0.2, 1500.0),
    "OV10": (0.3, 3000.0),
    "c310": (0.3, 3000.0),
}


def _root() -> Path:
    return Path(jsbsim.get_default_root_dir())


@cache
def wheel_aircraft() -> tuple[str, ...]:
    """The names of every model in the installed wheel (``aircraft/NAME/NAME.xml``), sorted."""
    folder = _root() / "aircraft"
    return tuple(sorted(entry.name for entry in folder.iterdir() if (entry / f"{entry.name}.xml").is_file()))


def check_aircraft_name(aircraft: str) -> None:
    """Refuse a name the wheel does not ship, with the list it does."""
    if aircraft not in wheel_aircraft():
        raise InputError(f"unknown aircraft {aircraft!r}; expected a model of the jsbsim wheel: "
                         f"{', '.join(wheel_aircraft())}")


@cache
def engine_kind(aircraft: str) -> str:
    """The type of the aircraft's first engine file (piston, turboprop, turbine, rocket, electric), or none."""
    check_aircraft_name(aircraft)
    text = (_root() / "aircraft" / aircraft / f"{aircraft}.xml").read_text(errors="replace")
    for engine in re.findall(r'<engine\s+file="([^"]+)"', text):
        for path in (_root() / "engine" / f"{engine}.xml",
                     _root() / "aircraft" / aircraft / "Engines" / f"{engine}.xml"):
            if path.is_file():
                found = re.search(r"<(piston|turboprop|turbine|rocket|electric)_engine",
                                  path.read_text(errors="replace"))
                if found:
                    return found.group(1)
    return "none"


def default_condition(aircraft: str) -> FlightCondition:
    """Where ``aircraft`` is trimmed when no Mach number or altitude is given."""
    return condition_for(aircraft)


def condition_for(aircraft: str, *, mach: float | None = None, altitude_m: float | None = None,
                  **position) -> FlightCondition:
    """The flight condition at ``mach`` and ``altitude_m``, each the aircraft's default where None;
    ``position``: heading and start point (:class:`FlightCondition`)."""
    default_mach, default_altitude_m = (AIRCRAFT_CONDITIONS.get(aircraft)
                                        or ENGINE_CONDITIONS[engine_kind(aircraft)])
    return FlightCondition.at(mach=default_mach if mach is None else mach,
                              altitude_m=default_altitude_m if altitude_m is None else altitude_m, **position)
