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


def pilot_inputs(*, times_s: np.ndarray, amplitudes_rad, frequency_hz: float) -> np.ndarray:
    """(N, m) pilot commands in rad, one square wave per surface (aileron, rudder; elevator), each
    at half the frequency of the one before.

    The paper excites the aileron only; a rudder input (zero by default) excites the
    rudder-column parameters too.
    """
    phase = 2.0 * np.pi * frequency_hz * np.asarray(times_s, dtype=float)
    # (as square_wave, for every sample at once)
    return np.column_stack([np.where(np.cos(phase / 2**i) >= 0.0, amplitude, -amplitude)
                            for i, amplitude in enumerate(amplitudes_rad)])
