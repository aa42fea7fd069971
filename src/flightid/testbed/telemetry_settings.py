"""The ``[telemetry]`` section of a scenario: where the MAVLink stream goes, its .tlog record, its
pace and its ids (the link itself: :mod:`flightid.testbed.telemetry`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightid.errors import InputError


@dataclass(frozen=True)
class Telemetry:
    mavlink: str = ""
    tlog: str = ""
    realtime: float = 0.0
    system_id: int = 1
    component_id: int = 1

    def check(self, where: str) -> None:
        if not (math.isfinite(self.realtime) and self.realtime >= 0):
            raise InputError(f"{where}: telemetry.realtime = {self.realtime}; expected a number >= 0 "
                             "(0 = as fast as possible)")
        for key in ("system_id", "component_id"):
            if not 1 <= getattr(self, key) <= 255:
                raise InputError(f"{where}: telemetry.{key} = {getattr(self, key)}; expected 1 to 255")
