"""The linear model's range of validity: how far the reachable model moves from the trim model
as the manoeuvre grows (docs/method.md section 11, ``flightid validate``).

The trim linearisation is the truth of an infinitesimal manoeuvre only. For each multiple of the
scenario's excitation amplitude, the default closed loop is flown on the nonlinear JSBSim
aircraft and its reachable model (the noise-free least-squares fit of the flown trajectory,
:mod:`flightid.evidence.evaluation`) is set against the trim model: the relative difference of
each parameter. Where that difference exceeds what an estimator is asked to reach (10 %), an
estimate scored against the trim model measures model mismatch, not estimator error.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.evidence.evaluation import evaluation_of
from flightid.testbed.loop import run_scenario
from flightid.testbed.parts import flown_excitation
from flightid.testbed.scenario import Scenario

#: Multiples of the scenario's excitation amplitude flown by default (0: the pilot's wave alone).
AMPLITUDE_SCALES = (0.0, 0.5, 1.0, 1.5)


@dataclass(frozen=True)
class ValidityPoint:
    """One manoeuvre size: the flown motion and the reachable model's distance from trim.

    Attributes
    ----------
    scale : float
        The multiple of the scenario's excitation amplitude.
    excitation_deg : tuple of float
        The excitation's peak amplitudes flown (aileron, rudder), deg.
    sideslip_rms_deg, roll_rate_rms_deg_s : float
        The size of the flown motion.
    names : tuple of str
    sensitive : ndarray of bool (p,)
    trim, reachable : ndarray (p,)
    end_reason : str
        ``"completed"``, or why the flight stopped (a manoeuvre too large for the loop departs,
        and its fit says nothing about the linear model).
    """

    scale: float
    excitation_deg: tuple[float, ...]
    sideslip_rms_deg: float
    roll_rate_rms_deg_s: float
    names: tuple[str, ...]
    sensitive: np.ndarray
    trim: np.ndarray
    reachable: np.ndarray
    end_reason: str = "completed"

    @property
    def difference(self) -> np.ndarray:
        """|reachable - trim| / |trim| per parameter."""
        return np.abs(self.reachable - self.trim) / np.abs(self.trim)

    @property
    def worst_sensitive(self) -> tuple[str, float]:
        """The sensitive parameter the farthest from trim, and its relative difference."""
        index = np.flatnonzero(self.sensitive)[np.argmax(self.difference[self.sensitive])]
        return self.names[index], float(self.difference[index])


def reachable_against_trim(scenario: Scenario, *, truth: TruthModel,
                           scales: tuple[float, ...] = AMPLITUDE_SCALES) -> list[ValidityPoint]:
    """Fly ``scenario`` on JSBSim once per excitation ``scales`` multiple; see the module docstring."""
    points = []
    for scale in scales:
        amplitude = tuple(scale * a for a in flown_excitation(scenario, truth).amplitude_deg)
        flown = scenario.replace(flight={"plant": "jsbsim"}, excitation={"amplitude_deg": amplitude})
        result = run_scenario(flown, truth=truth)
        scored = evaluation_of(result)
        roll_rate = result.column(f"true_{truth.state_names[0]}")
        points.append(ValidityPoint(
            scale=float(scale), excitation_deg=amplitude, sideslip_rms_deg=scored.sideslip_rms_deg,
            roll_rate_rms_deg_s=float(np.degrees(np.sqrt(np.mean(roll_rate**2)))), names=scored.names,
            sensitive=scored.sensitive, trim=scored.trim[-1], reachable=scored.reachable[-1],
            end_reason=result.end_reason))
    return points


def validity_table(points: list[ValidityPoint]) -> str:
    """The points as a text table: motion size, then each sensitive parameter's distance from trim."""
    names = [n for n, s in zip(points[0].names, points[0].sensitive, strict=True) if s]
    lines = [f"  {'scale':>5} {'excitation':>12} {'beta RMS':>9} {'p RMS':>7} "
             + "".join(f"{n:>7}" for n in names) + "  farthest from trim",
             f"  {'':>5} {'deg':>12} {'deg':>9} {'deg/s':>7}" + "".join(f"{'%':>7}" for _ in names)]
    for point in points:
        motion = (f"  {point.scale:>5g} {'/'.join(f'{a:g}' for a in point.excitation_deg):>12} "
                  f"{point.sideslip_rms_deg:>9.2f} {point.roll_rate_rms_deg_s:>7.1f} ")
        if point.end_reason != "completed":
            lines.append(motion + f"  not flown through: {point.end_reason}")
            continue
        name, worst = point.worst_sensitive
        lines.append(motion + "".join(f"{100 * d:>7.1f}" for d in point.difference[point.sensitive])
                     + f"  {name} {100 * worst:.1f} %")
    return "\n".join(lines)


def write_validity_csv(points: list[ValidityPoint], path: Path) -> Path:
    """One row per point: scale, excitation, motion size, then reachable and difference per parameter."""
    names = points[0].names
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["scale", "end_reason", "excitation_aileron_deg", "excitation_rudder_deg", "sideslip_rms_deg",
                         "roll_rate_rms_deg_s", *(f"trim_{n}" for n in names), *(f"reachable_{n}" for n in names),
                         *(f"difference_{n}" for n in names)])
        for point in points:
            writer.writerow([point.scale, point.end_reason, *point.excitation_deg, point.sideslip_rms_deg,
                             point.roll_rate_rms_deg_s, *point.trim, *point.reachable, *point.difference])
    return Path(path)
