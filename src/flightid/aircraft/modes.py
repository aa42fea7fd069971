"""The lateral-directional modes of a continuous state matrix: roll, spiral, Dutch roll."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightid.control.reference import classify_lateral_eigenvalues


@dataclass(frozen=True)
class Mode:
    """One lateral mode.

    Attributes
    ----------
    name : str
        ``"roll subsidence"``, ``"spiral"`` or ``"Dutch roll"``.
    eigenvalue : complex
        Continuous-time eigenvalue (1/s); for the Dutch roll the one with positive imaginary part.
    time_constant_s : float
        ``-1/Re(eigenvalue)``: positive when stable; for an unstable real mode negative (its
        doubling time is ``ln 2 / Re``).
    frequency_rad_s, damping : float
        Natural frequency and damping ratio (1 and sign(-Re) for real modes, by convention
        frequency = |eigenvalue|).
    """

    name: str
    eigenvalue: complex
    time_constant_s: float
    frequency_rad_s: float
    damping: float

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0

    def describe(self) -> str:
        ev = self.eigenvalue
        if abs(ev.imag) > 0.0:
            return (
                f"{self.name:<16} {ev.real:+.4f} ± {abs(ev.imag):.4f}j 1/s   "
                f"frequency {self.frequency_rad_s:.3f} rad/s, damping {self.damping:.3f}"
            )
        if self.stable:
            return f"{self.name:<16} {ev.real:+.4f} 1/s            time constant {self.time_constant_s:.3f} s"
        return f"{self.name:<16} {ev.real:+.4f} 1/s            unstable, doubling time {np.log(2) / ev.real:.1f} s"


def lateral_modes(A_continuous: np.ndarray) -> tuple[Mode, Mode, Mode]:
    """Classify the eigenvalues of a 4-state lateral model (p, r, beta, phi).

    The complex pair is the Dutch roll; of the two real eigenvalues the more negative is the
    roll subsidence, the other the spiral (:func:`flightid.control.classify_lateral_eigenvalues`).
    Returns ``(roll, spiral, dutch_roll)``.

    Raises
    ------
    InputError
        When the matrix does not have one complex pair and two real eigenvalues (the usual
        aircraft lateral structure), since then the names would not mean anything.
    """
    # One classifier serves the truth model and the reference model (flightid.control).
    named = classify_lateral_eigenvalues(np.linalg.eigvals(np.asarray(A_continuous, dtype=float)))

    def real_mode(name: str, value: float) -> Mode:
        return Mode(name, complex(value), -1.0 / value if value else np.inf, abs(value), float(np.sign(-value)))

    roll = real_mode("roll subsidence", named["roll"].real)
    spiral = real_mode("spiral", named["spiral"].real)
    ev = named["dutch_roll"]
    frequency = abs(ev)
    dutch_roll = Mode("Dutch roll", ev, -1.0 / ev.real if ev.real else np.inf, frequency, -ev.real / frequency)
    return roll, spiral, dutch_roll
