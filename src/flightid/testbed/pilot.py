"""The pilot's input to the reference model (paper section 8.2)."""

from __future__ import annotations

import math

import numpy as np


def square_wave(time_s: float, *, amplitude: float, frequency_hz: float) -> float:
    """A square wave phased as a cosine: the first pulse is half a pulse wide.

    Phased so, the bank it commands oscillates about wings level rather than about one side
    (docs/method.md section 10).
    """
    return amplitude if math.cos(2.0 * math.pi * frequency_hz * time_s) >= 0.0 else -amplitude


def pilot_inputs(*, times_s: np.ndarray, aileron_amplitude_rad: float, rudder_amplitude_rad: float,
                 frequency_hz: float) -> np.ndarray:
    """(N, 2) pilot commands (aileron, rudder) in rad: square waves, the rudder's at half the frequency.

    The paper excites the aileron only; a rudder input (zero by default) excites the
    rudder-column parameters too.
    """
    phase = 2.0 * np.pi * frequency_hz * np.asarray(times_s, dtype=float)
    # (as square_wave, for every sample at once)
    aileron = np.where(np.cos(phase) >= 0.0, aileron_amplitude_rad, -aileron_amplitude_rad)
    rudder = np.where(np.cos(phase / 2) >= 0.0, rudder_amplitude_rad, -rudder_amplitude_rad)
    return np.column_stack([aileron, rudder])
