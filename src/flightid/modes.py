"""The modes of a linear model and their level-1 limits: roll, spiral and Dutch roll on the lateral
axis, short period and phugoid on the longitudinal.

One :class:`Mode` type serves the truth model (:mod:`flightid.aircraft`) and the reference model
(:mod:`flightid.control`), which is why it lives beside them rather than in either. The limits
are MIL-F-8785C level 1 for category A flight phases of a class IV aircraft, as docs/method.md section 8
restates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightid.errors import InputError

__all__ = ["MODE_NAMES", "Mode", "axis_modes", "classify_lateral_eigenvalues", "lateral_modes", "longitudinal_modes"]

LEVEL1_ROLL_TIME_CONSTANT_MAX_S = 1.0  # MIL-F-8785C 3.3.1.2, roll mode
LEVEL1_DUTCH_ROLL_DAMPING_MIN = 0.4  # MIL-F-8785C 3.3.1.1, Dutch roll
LEVEL1_DUTCH_ROLL_FREQUENCY_MIN_RAD_S = 1.0  # MIL-F-8785C 3.3.1.1, Dutch roll
LEVEL1_SPIRAL_TIME_TO_DOUBLE_MIN_S = 12.0  # MIL-F-8785C 3.3.1.3: stable, or doubles in >= 12 s
LEVEL1_SHORT_PERIOD_DAMPING = (0.35, 1.30)  # MIL-F-8785C 3.2.2.1.2, category A
LEVEL1_PHUGOID_DAMPING_MIN = 0.04  # MIL-F-8785C 3.2.1.2
# An eigenvalue counts as real when |Im| is below this fraction of max(1, |lambda|).
REAL_EIGENVALUE_TOLERANCE = 1e-9

MODE_NAMES = ("roll", "spiral", "dutch_roll")
_LABELS = {"roll": "roll subsidence", "spiral": "spiral", "dutch_roll": "Dutch roll",
           "short_period": "short period", "phugoid": "phugoid",
           "short_period_fast": "short period, fast", "short_period_slow": "short period, slow",
           "phugoid_fast": "phugoid, fast", "phugoid_slow": "phugoid, slow"}
#: The modes that are a pair of eigenvalues when oscillatory (a real pair is two modes, "_fast" and "_slow").
_PAIRED = ("short_period", "phugoid")
_LEVEL1_TARGETS = {
    "roll": f"stable, time constant <= {LEVEL1_ROLL_TIME_CONSTANT_MAX_S} s",
    "spiral": f"stable, or time to double >= {LEVEL1_SPIRAL_TIME_TO_DOUBLE_MIN_S} s",
    "dutch_roll": f"damping >= {LEVEL1_DUTCH_ROLL_DAMPING_MIN}, frequency >= "
                  f"{LEVEL1_DUTCH_ROLL_FREQUENCY_MIN_RAD_S} rad/s",
    "short_period": f"damping {LEVEL1_SHORT_PERIOD_DAMPING[0]} to {LEVEL1_SHORT_PERIOD_DAMPING[1]}",
    "phugoid": f"damping >= {LEVEL1_PHUGOID_DAMPING_MIN}",
}


@dataclass(frozen=True)
class Mode:
    """One mode, in continuous-time terms.

    Attributes
    ----------
    name : str
        ``"roll"`` (roll subsidence), ``"spiral"`` or ``"dutch_roll"``; ``"short_period"`` or
        ``"phugoid"`` (each, where its pair is real, two: ``"short_period_fast"``, ``"..._slow"``).
    eigenvalue : complex
        Continuous eigenvalue [1/s] (of a discrete model: ``log(z) / dt``); for an oscillation
        the one with positive imaginary part.
    eigenvalue_discrete : complex or None
        The eigenvalue ``z`` of the discrete state matrix, for a discrete model.
    """

    name: str
    eigenvalue: complex
    eigenvalue_discrete: complex | None = None

    @property
    def oscillatory(self) -> bool:
        return self.name in ("dutch_roll", *_PAIRED)

    @property
    def _kind(self) -> str:
        """The mode's family: its name without a real pair's ``_fast`` / ``_slow``."""
        return self.name.removesuffix("_fast").removesuffix("_slow")

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0

    @property
    def time_constant_s(self) -> float | None:
        """``-1 / Re(eigenvalue)`` of a real mode (negative: divergent); None for an oscillation."""
        if self.oscillatory:
            return None
        return -1.0 / self.eigenvalue.real if self.eigenvalue.real else math.inf

    @property
    def frequency_rad_s(self) -> float | None:
        """Natural frequency ``|eigenvalue|`` of an oscillation; None for the real modes."""
        return abs(self.eigenvalue) if self.oscillatory else None

    @property
    def damping(self) -> float | None:
        """Damping ratio ``-Re / |eigenvalue|`` of an oscillation; None for the real modes."""
        return -self.eigenvalue.real / abs(self.eigenvalue) if self.oscillatory else None

    @property
    def level1_target(self) -> str:
        """The MIL-F-8785C level-1 category-A requirement this mode is checked against."""
        return _LEVEL1_TARGETS[self._kind]

    @property
    def meets_level1(self) -> bool:
        if self.name == "roll":
            return bool(0.0 < self.time_constant_s <= LEVEL1_ROLL_TIME_CONSTANT_MAX_S)
        if self.name == "spiral":
            real = self.eigenvalue.real
            return bool(real <= 0.0 or math.log(2.0) / real >= LEVEL1_SPIRAL_TIME_TO_DOUBLE_MIN_S)
        if self.name == "short_period":
            low, high = LEVEL1_SHORT_PERIOD_DAMPING
            return bool(low <= self.damping <= high)
        if self.name == "phugoid":
            return bool(self.damping >= LEVEL1_PHUGOID_DAMPING_MIN)
        if self._kind == "short_period":     # a real pair: damped past critical, level 1 while both are stable
            return bool(self.stable)
        if self._kind == "phugoid":
            return bool(self.stable)
        return bool(self.damping >= LEVEL1_DUTCH_ROLL_DAMPING_MIN
                    and self.frequency_rad_s >= LEVEL1_DUTCH_ROLL_FREQUENCY_MIN_RAD_S)

    def describe(self) -> str:
        """One line: the eigenvalue and what it means, and the level-1 verdict."""
        ev, label = self.eigenvalue, _LABELS[self.name]
        verdict = "level 1" if self.meets_level1 else f"not level 1 ({self.level1_target})"
        if self.oscillatory:
            text = (f"{ev.real:+.4f} ± {abs(ev.imag):.4f}j 1/s   frequency {self.frequency_rad_s:.3f} rad/s, "
                    f"damping {self.damping:.3f}")
        elif self.stable:
            text = f"{ev.real:+.4f} 1/s            time constant {self.time_constant_s:.3f} s"
        elif ev.real == 0.0:
            text = f"{ev.real:+.4f} 1/s            neutral"
        else:
            text = f"{ev.real:+.4f} 1/s            unstable, doubling time {math.log(2) / ev.real:.1f} s"
        return f"{label:<19} {text}   {verdict}"


def classify_lateral_eigenvalues(eigenvalues) -> dict[str, complex]:
    """Split four continuous eigenvalues into roll (fast real), spiral (slow real) and Dutch roll
    (the oscillatory pair, its upper member).

    Raises
    ------
    InputError
        When they are not two real eigenvalues and one complex pair (the usual aircraft lateral
        structure), since then the names would not mean anything.
    """
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    is_real = np.abs(eigenvalues.imag) <= REAL_EIGENVALUE_TOLERANCE * np.maximum(1.0, np.abs(eigenvalues))
    real = np.sort(eigenvalues[is_real].real)
    oscillatory = eigenvalues[~is_real]
    if real.size != 2 or oscillatory.size != 2:
        raise InputError(
            f"eigenvalues {np.round(eigenvalues, 6).tolist()} are not two real modes and one "
            "oscillatory pair (roll, spiral, Dutch roll)."
        )
    dutch_roll = oscillatory[np.argmax(oscillatory.imag)]
    return {"roll": complex(real[0]), "spiral": complex(real[1]), "dutch_roll": complex(dutch_roll)}


def lateral_modes(A, *, dt: float | None = None) -> dict[str, Mode]:
    """The roll, spiral and Dutch-roll modes of a 4-state lateral ``A`` (p, r, beta, phi).

    ``A`` is continuous, or discrete with sample time ``dt`` (its eigenvalues ``z`` are mapped to
    ``log(z) / dt``). Returns ``{"roll": Mode, "spiral": Mode, "dutch_roll": Mode}``.
    """
    return _modes(A, dt, classify_lateral_eigenvalues)


def _modes(A, dt, classify) -> dict[str, Mode]:
    A = np.asarray(A, dtype=float)
    if A.shape != (4, 4):
        raise InputError(f"Dimensions of `A` {A.shape} are inconsistent. Expected (4, 4): one axis's model.")
    eigenvalues = np.linalg.eigvals(A)
    if dt is None:
        return {name: Mode(name, value) for name, value in classify(eigenvalues).items()}
    continuous = np.log(eigenvalues.astype(complex)) / dt
    return {name: Mode(name, value, complex(eigenvalues[int(np.argmin(np.abs(continuous - value)))]))
            for name, value in classify(continuous).items()}


def classify_longitudinal_eigenvalues(eigenvalues) -> dict[str, complex]:
    """Split four continuous eigenvalues into the short period (the pair of largest magnitude) and
    the phugoid (the other pair): a complex pair is one mode (its upper member), a real pair two
    (``_fast`` the larger magnitude).

    Raises
    ------
    InputError
        When the four do not split into two pairs (a complex eigenvalue whose conjugate falls in
        the other pair), since then the names would not mean anything.
    """
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    if eigenvalues.size != 4:
        raise InputError(f"{eigenvalues.size} eigenvalues; expected 4 (the longitudinal model)")
    order = np.argsort(-np.abs(eigenvalues))
    found = {}
    for name, pair in zip(_PAIRED, (eigenvalues[order[:2]], eigenvalues[order[2:]]), strict=True):
        is_real = np.abs(pair.imag) <= REAL_EIGENVALUE_TOLERANCE * np.maximum(1.0, np.abs(pair))
        if is_real.all():
            fast, slow = sorted(pair.real, key=abs, reverse=True)
            found[f"{name}_fast"], found[f"{name}_slow"] = complex(fast), complex(slow)
        elif not is_real.any() and abs(pair[0] - np.conj(pair[1])) <= 1e-6 * max(1.0, abs(pair[0])):
            found[name] = complex(pair[np.argmax(pair.imag)])
        else:
            raise InputError(f"eigenvalues {np.round(eigenvalues, 6).tolist()} are not two pairs "
                             "(short period, phugoid)")
    return found


def longitudinal_modes(A, *, dt: float | None = None) -> dict[str, Mode]:
    """The short-period and phugoid modes of a 4-state longitudinal ``A`` (V, alpha, q, theta),
    continuous or discrete with sample time ``dt`` (as :func:`lateral_modes`)."""
    return _modes(A, dt, classify_longitudinal_eigenvalues)


def axis_modes(A, *, axis: str, dt: float | None = None) -> dict[str, Mode]:
    """The modes of a 4-state ``A`` of the ``axis`` ("lateral" or "longitudinal")."""
    return (longitudinal_modes if axis == "longitudinal" else lateral_modes)(A, dt=dt)
