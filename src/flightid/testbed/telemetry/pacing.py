"""When to send: the stream schedule by simulated time, and the pace against the wall clock."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

from flightid.errors import InputError

STREAM_RATES_HZ: Mapping[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 10.0,
    "GLOBAL_POSITION_INT": 10.0,
    "ATTITUDE": 25.0,
    "VFR_HUD": 10.0,
}
"""Message rates per second of simulated time, in the order a due set is sent."""

PACING_MAX_LAG_S = 1.0


class StreamSchedule:
    """Which streams are due: one message per slot of a grid of simulated time, per stream.

    Stream ``name`` at ``rate_hz`` is due at the first call in each slot
    ``floor(time_s * rate_hz)``, whatever the caller's rate: a 120 Hz plant sends ATTITUDE
    at 25 Hz, a 5 Hz plant at 5 Hz.

    Parameters
    ----------
    rates_hz : mapping of str to float
        Messages per second of simulated time, by stream; due streams are listed in this order.
    """

    def __init__(self, rates_hz: Mapping[str, float] = STREAM_RATES_HZ) -> None:
        self._rates_hz = dict(rates_hz)
        self._last_slot: dict[str, int] = {}

    def due(self, time_s: float) -> list[str]:
        """The streams to send at `time_s`, each at most once per slot."""
        names = []
        for name, rate_hz in self._rates_hz.items():
            # The tolerance keeps t = 24 * (1 / 120) s from falling short of the 0.2 s slot.
            slot = math.floor(time_s * rate_hz + 1e-6)
            if self._last_slot.get(name) != slot:
                self._last_slot[name] = slot
                names.append(name)
        return names


class RealtimePacer:
    """Sleeps so that simulated time advances at `realtime` times the wall clock.

    After a stall of more than a second (or a jump back in simulated time) the pace restarts
    from the current sample rather than catching up.

    Parameters
    ----------
    realtime : float
        0 runs as fast as possible; 1.0 is a live view.

    Raises
    ------
    InputError
        `realtime` is not a finite number >= 0.
    """

    def __init__(self, realtime: float) -> None:
        if not (isinstance(realtime, (int, float)) and math.isfinite(realtime) and realtime >= 0):
            raise InputError(f"realtime factor must be a number >= 0, got {realtime!r}")
        self.realtime = float(realtime)
        self._anchor: tuple[float, float] | None = None

    def wait(self, time_s: float) -> None:
        """Return when the wall clock has reached simulated time `time_s` (at once if not pacing)."""
        if self.realtime <= 0.0:
            return
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = (now, time_s)
            return
        wall0, sim0 = self._anchor
        target = wall0 + (time_s - sim0) / self.realtime
        if target > now:
            time.sleep(target - now)
        elif now - target > PACING_MAX_LAG_S or time_s < sim0:
            self._anchor = (now, time_s)
