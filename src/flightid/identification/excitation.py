"""Designed inputs that make a flight informative: orthogonal multisines, doublets, 3-2-1-1 (docs/method.md section 11).

Orthogonal phase-optimised multisines in the manner of Morelli's flight-test inputs: over a window
of T_w seconds, input j is

    u_j(t) = sum_{k in K_j} a sin(2 pi k t / T_w + phi_k)

with the harmonic sets K_j (every harmonic of 1/T_w inside the band) dealt out over the inputs in
turn, so that the inputs' spectra do not overlap and they are mutually orthogonal over the window.
The phases start from Schroeder's, phi_k = -pi k (k - 1) / M for the M harmonics of an input, and
are then improved for a low relative peak factor

    RPF = (max u - min u) / (2 sqrt(2) rms(u))          (a square wave 0.71, a sine 1.0)

by the clipping iteration of Van der Ouderaa, Schoukens and Renneboog (1988): clip the signal,
keep the phases of its harmonics, rebuild with the original amplitudes. Each input is scaled so
that its peak is the amplitude asked for: a lower RPF is more power for the same surface travel.

The doublet and the 3-2-1-1 are the classic single-surface inputs, for comparison: the surfaces
take turns, one pulse train each per window.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from flightid.arrays import frozen
from flightid.errors import InputError

__all__ = ["KINDS", "Multisine", "designed_input", "relative_peak_factor", "orthogonal_multisine"]

#: Input kinds :func:`designed_input` makes ("none" is no input at all).
KINDS = ("none", "multisine", "doublet", "3211")
#: Clipping iterations of the phase optimisation, and the clipping level (fraction of the peak).
PHASE_ITERATIONS = 300
CLIP_LEVEL = 0.9


def relative_peak_factor(signal: np.ndarray) -> float:
    """RPF = (max - min) / (2 sqrt(2) rms) of a zero-mean signal (1.0 for a sine)."""
    signal = np.asarray(signal, dtype=float)
    rms = math.sqrt(float(np.mean(signal**2)))
    return float((signal.max() - signal.min()) / (2.0 * math.sqrt(2.0) * rms)) if rms > 0 else math.inf


@dataclass(frozen=True, eq=False)
class Multisine:
    """An orthogonal multisine over ``m`` inputs (a value).

    Attributes
    ----------
    period_s : float
        The window T_w; the base frequency is 1 / T_w.
    harmonics : tuple of ndarray of int
        K_j, the harmonic numbers of each input (disjoint).
    phases : tuple of ndarray
        phi_k of each input's harmonics [rad].
    amplitudes : ndarray (m,)
        Each harmonic's amplitude a_j, so that input j peaks at the amplitude asked for.
    """

    period_s: float
    harmonics: tuple[np.ndarray, ...]
    phases: tuple[np.ndarray, ...]
    amplitudes: np.ndarray

    def __call__(self, times_s) -> np.ndarray:
        """The inputs at ``times_s``: (len(times_s), m)."""
        t = np.asarray(times_s, dtype=float)[:, None]
        return np.column_stack([
            a * np.sin(2.0 * np.pi * k[None, :] * t / self.period_s + phi[None, :]).sum(axis=1)
            for k, phi, a in zip(self.harmonics, self.phases, self.amplitudes, strict=True)])

    def frequencies_hz(self, input_index: int) -> np.ndarray:
        """The frequencies of input ``input_index``'s harmonics, Hz."""
        return self.harmonics[input_index] / self.period_s

    def peak_factors(self, sample_time_s: float) -> np.ndarray:
        """The RPF of each input over one window, sampled every ``sample_time_s``."""
        values = self(np.arange(round(self.period_s / sample_time_s)) * sample_time_s)
        return np.array([relative_peak_factor(column) for column in values.T])


def orthogonal_multisine(*, peak_amplitudes, period_s: float, band_hz: tuple[float, float],
                         sample_time_s: float) -> Multisine:
    """The orthogonal, phase-optimised multisine of the module docstring (designed once per
    process for each set of arguments: the phase iteration takes tens of milliseconds).

    Parameters
    ----------
    peak_amplitudes : array_like (m,)
        Each input's peak value (its unit is the result's).
    period_s : float
        The window T_w; an integer number of samples, so the sampled inputs stay orthogonal.
    band_hz : (float, float)
        Harmonics k / T_w within [low, high] are used, below the Nyquist frequency.
    sample_time_s : float
        The sample time the input will be held at (bounds the band).
    """
    return _designed_multisine(tuple(float(a) for a in np.atleast_1d(peak_amplitudes)), float(period_s),
                               (float(band_hz[0]), float(band_hz[1])), float(sample_time_s))


@functools.lru_cache(maxsize=64)
def _designed_multisine(peak_amplitudes: tuple[float, ...], period_s: float, band_hz: tuple[float, float],
                        sample_time_s: float) -> Multisine:
    peaks = np.asarray(peak_amplitudes, dtype=float)
    m = peaks.size
    samples = period_s / sample_time_s
    if abs(samples - round(samples)) > 1e-9 * samples:
        raise InputError(f"excitation period {period_s} s is not a whole number of {sample_time_s} s samples")
    low, high = band_hz
    high = min(high, 0.5 / sample_time_s * (1.0 - 1e-9))
    numbers = np.arange(math.ceil(low * period_s - 1e-9), math.floor(high * period_s + 1e-9) + 1)
    numbers = numbers[numbers >= 1]
    if numbers.size < m:
        raise InputError(f"excitation band {low:g}-{high:g} Hz holds {numbers.size} harmonics of 1/{period_s:g} s; "
                         f"expected at least one per input ({m})")
    harmonics = tuple(numbers[j::m] for j in range(m))
    # The surfaces hold each sample: peak factor and peak are those of the sampled input.
    t = np.arange(round(samples)) * sample_time_s
    phases = tuple(_low_peak_phases(k, period_s, t) for k in harmonics)
    unit = Multisine(period_s, harmonics, phases, np.ones(m))
    amplitudes = peaks / np.max(np.abs(unit(t)), axis=0)
    return Multisine(float(period_s), tuple(frozen(k, int) for k in harmonics), tuple(frozen(p) for p in phases),
                     frozen(amplitudes))


def _low_peak_phases(harmonics: np.ndarray, period_s: float, t: np.ndarray) -> np.ndarray:
    """Schroeder's phases, then the clipping iteration on the samples ``t``; the phases of lowest
    RPF met."""
    M = harmonics.size
    phases = -np.pi * np.arange(1, M + 1) * np.arange(M) / M                 # Schroeder
    basis = 2.0 * np.pi * np.outer(t, harmonics) / period_s                 # (points, M)
    sin_basis, cos_basis = np.sin(basis), np.cos(basis)
    best, best_rpf = phases, math.inf
    for _ in range(PHASE_ITERATIONS):
        signal = np.sin(basis + phases).sum(axis=1)
        rpf = relative_peak_factor(signal)
        if rpf < best_rpf:
            best, best_rpf = phases.copy(), rpf
        limit = CLIP_LEVEL * np.max(np.abs(signal))
        clipped = np.clip(signal, -limit, limit)
        # Phases of the clipped signal's harmonics: for sin(w t + phi), the Fourier coefficient is
        # sum(x sin w t) + i sum(x cos w t) = (N/2) e^{i phi}.
        phases = np.angle(clipped @ sin_basis + 1j * (clipped @ cos_basis))
    return best


def designed_input(kind: str, *, times_s, peak_amplitudes, period_s: float, band_hz: tuple[float, float],
                   sample_time_s: float, start_s: float = 0.0, end_s: float = math.inf) -> np.ndarray:
    """The designed input ``kind`` (one of :data:`KINDS`) at ``times_s``, zero outside
    [start_s, end_s): (len(times_s), m).

    A multisine repeats every ``period_s`` from ``start_s``. The doublet (+a, -a) and the 3-2-1-1
    (+a for 3 units, -a for 2, +a, -a) are flown by each surface in turn, one window each, with
    their widths from the band: the doublet's pulse is half a period of the band's geometric
    centre, the 3-2-1-1's seven units span one period of its low end.
    """
    t = np.asarray(times_s, dtype=float)
    peaks = np.asarray(peak_amplitudes, dtype=float)
    m = peaks.size
    out = np.zeros((t.size, m))
    if kind == "none" or not np.any(peaks > 0):
        return out
    window = (t >= start_s - 1e-9) & (t < end_s - 1e-9)
    local = t - start_s
    if kind == "multisine":
        signal = orthogonal_multisine(peak_amplitudes=peaks, period_s=period_s, band_hz=band_hz,
                                      sample_time_s=sample_time_s)
        out[window] = signal(local[window])
        return out
    if kind == "doublet":
        width = 0.5 / math.sqrt(band_hz[0] * band_hz[1])           # half a period at the band's centre
        units, pattern = 2, (1.0, -1.0)
    elif kind == "3211":
        width = min(1.0 / (7.0 * band_hz[0]), period_s / (7.0 * 2))
        units, pattern = 7, (1, 1, 1, -1, -1, 1, -1)
    else:
        raise InputError(f"excitation kind {kind!r}; expected one of: {', '.join(KINDS)}")
    turn = np.floor(local / period_s).astype(int) % m                   # whose window it is
    step = np.floor((local % period_s) / width + 1e-9).astype(int)
    active = window & (step < units)
    for j in range(m):
        mine = active & (turn == j)
        out[mine, j] = peaks[j] * np.asarray(pattern, dtype=float)[step[mine]]
    return out
