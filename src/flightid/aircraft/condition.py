"""Flight conditions: where and how fast the aircraft is trimmed."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from flightid.errors import InputError

#: Edwards Air Force Base, California (runway 04R/22L threshold area): the start point of every
#: flight unless a scenario names another. Home of USAF F-16 flight test.
EDWARDS_AFB_LATITUDE_DEG = 34.9054
EDWARDS_AFB_LONGITUDE_DEG = -117.8839


@dataclass(frozen=True)
class FlightCondition:
    """A trim point: Mach number, altitude and where the flight starts.

    Parameters
    ----------
    mach : float
        Flight Mach number, > 0.
    altitude_m : float
        Altitude above mean sea level in metres, >= 0.
    heading_deg : float
        True heading at trim, degrees.
    latitude_deg, longitude_deg : float
        Geodetic start point of the flight, degrees.
    name : str
        A label for reports ("FC2").
    """

    mach: float
    altitude_m: float
    heading_deg: float = 0.0
    latitude_deg: float = EDWARDS_AFB_LATITUDE_DEG
    longitude_deg: float = EDWARDS_AFB_LONGITUDE_DEG
    name: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mach) and self.mach > 0.0):
            raise InputError(f"flight condition: Mach {self.mach} is not valid; expected a number > 0")
        if not (math.isfinite(self.altitude_m) and self.altitude_m >= 0.0):
            raise InputError(
                f"flight condition: altitude {self.altitude_m} m is not valid; expected >= 0 m above sea level"
            )
        if not -90.0 <= self.latitude_deg <= 90.0:
            raise InputError(f"flight condition: latitude {self.latitude_deg} deg; expected -90 to 90")
        if not -180.0 <= self.longitude_deg <= 180.0:
            raise InputError(f"flight condition: longitude {self.longitude_deg} deg; expected -180 to 180")

    @classmethod
    def at(cls, *, mach: float, altitude_m: float, **position) -> FlightCondition:
        """The condition at ``mach`` and ``altitude_m``, named "FC2" when it is the paper's FC2."""
        name = FC2.name if (mach, altitude_m) == (FC2.mach, FC2.altitude_m) else ""
        return cls(mach=mach, altitude_m=altitude_m, name=name, **position)

    @property
    def label(self) -> str:
        """``"FC2 (Mach 0.9, 3000 m)"`` or ``"Mach 0.6, 6000 m"``."""
        text = f"Mach {self.mach:g}, {self.altitude_m:g} m"
        return f"{self.name} ({text})" if self.name else text

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> FlightCondition:
        return cls(**data)


#: The paper's flight condition FC2 (section 8.2): Mach 0.9 at 3000 m.
FC2 = FlightCondition(mach=0.9, altitude_m=3000.0, name="FC2")
