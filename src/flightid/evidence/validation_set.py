"""Validation manoeuvres: fresh flights a model is judged on, flown once per aircraft and reused.

An identified model is judged by what it predicts on flights the identifier has not seen
(:mod:`flightid.identification.prediction`). The set depends on the aircraft, its flight
condition and its changes, never on the run being judged, so it is flown once per case in a
process and reused (:func:`validation_set`). Three groups:

- ``regime``: fresh realisations of the flight's own excitation, at its amplitude: the window
  1.25 and 0.75 times as long, the band moved in (another set of harmonics and phases). With no
  excitation, the pilot's wave alone.
- ``other``: the other waveforms (a 3211 and doublets, each surface in turn; with a 3211 or
  doublet excitation, the multisine in its place) at the flight's amplitude.
- ``small``: the first of each of the above at half the amplitude.

Every validation flight is 60 s with the pilot's wave, the manoeuvre entering where the flight's
excitation does, on the same plant at the same condition. It is flown by the model-following
law with fixed gains designed on the trim model, on the true state and without measurement
noise (the set judges models, not sensors), in calm air. The aircraft is as it is at the moment
being judged (:meth:`~flightid.testbed.faults.Faults.aircraft_at`): after a loss of aileron
effectiveness the validation aircraft has it from the start. The input recorded is the one the
identifier is given, in the form the scenario names (``[estimator] input``).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.identification.prediction import Trajectories
from flightid.testbed.faults import Faults
from flightid.testbed.fixed_gains import fly_fixed_gains
from flightid.testbed.parts import flown_excitation, truth_for
from flightid.testbed.scenario import Excitation, Scenario

GROUPS = ("regime", "other", "small")
#: Length of each validation flight, s.
FLIGHT_S = 60.0
#: Length of the simulated segments, s: several Dutch-roll periods (1.2 s at FC2), short against
#: the spiral's doubling time (48 s), so an unstable spiral does not decide the score.
SEGMENT_S = 10.0
#: The fresh realisations of the excitation: (window factor, band low factor, band high factor).
REALISATIONS = ((1.25, 1.2, 0.92), (0.75, 1.0, 0.83))
SMALL_FRACTION = 0.5
WAVEFORMS = ("multisine", "3211", "doublet")


@dataclass(frozen=True)
class Manoeuvre:
    """One validation flight's designed input (besides the pilot's wave)."""

    group: str
    kind: str
    amplitude_deg: tuple[float, ...]
    period_s: float
    band_hz: tuple[float, float]

    @property
    def label(self) -> str:
        amplitude = "/".join(f"{a:g}" for a in self.amplitude_deg)
        return "the pilot's wave alone" if self.kind == "none" else (
            f"{self.kind} {amplitude} deg, {self.period_s:g} s, {self.band_hz[0]:.3g}-{self.band_hz[1]:.3g} Hz")


def manoeuvres(excitation: Excitation, *, dt: float) -> tuple[Manoeuvre, ...]:
    """The validation manoeuvres of a flight with this excitation (module docstring)."""
    amplitude, period, (low, high) = tuple(excitation.amplitude_deg), excitation.period_s, tuple(excitation.band_hz)
    half = tuple(SMALL_FRACTION * a for a in amplitude)

    def whole(seconds: float) -> float:               # a window of whole samples keeps a multisine orthogonal
        return round(seconds / dt) * dt

    if excitation.kind == "none":
        regime = [Manoeuvre("regime", "none", amplitude, period, (low, high))]
    else:
        regime = [Manoeuvre("regime", excitation.kind, amplitude, whole(period * w), (low * a, high * b))
                  for w, a, b in REALISATIONS]
    other = [Manoeuvre("other", kind, amplitude, period, (low, high)) for kind in WAVEFORMS
             if kind != excitation.kind and not (excitation.kind in ("none", "multisine") and kind == "multisine")]
    small = [dataclasses.replace(m, group="small", amplitude_deg=half) for m in (regime[0], other[0])
             if m.kind != "none"]
    return tuple(regime + other + small)


@dataclass(frozen=True, eq=False)
class ValidationFlight:
    """One validation manoeuvre as flown: the true state x (N+1, n) and the identifier's input u (N, m);
    ``end_reason`` is "completed" or why it stopped (then x and u end there)."""

    manoeuvre: Manoeuvre
    x: np.ndarray
    u: np.ndarray
    end_reason: str = "completed"


@dataclass(frozen=True, eq=False)
class ValidationSet:
    """The validation flights of one aircraft as it is (module docstring).

    Attributes
    ----------
    flights : tuple of ValidationFlight
    state_names : tuple of str
    segment_samples : int
        Samples per simulated segment.
    dt : float
        Sample time, s.
    aircraft : Faults
        The changes the validation aircraft carries (none: the aircraft as trimmed).
    """

    flights: tuple[ValidationFlight, ...]
    state_names: tuple[str, ...]
    segment_samples: int
    dt: float
    aircraft: Faults

    @property
    def groups(self) -> tuple[str, ...]:
        """The groups that have a completed flight, in :data:`GROUPS` order."""
        return tuple(g for g in GROUPS if self.trajectories(g))

    def trajectories(self, group: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """(x, u) of the group's completed flights."""
        return [(f.x, f.u) for f in self.flights if f.manoeuvre.group == group and f.end_reason == "completed"]

    def score(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """``{"fit": (groups, n), "nrmse": (groups, n)}``: the simulation fit % and the one-step NRMSE of
        the model [A B] (n, n+m), each the mean over the group's flights (groups in :attr:`groups`);
        for a stack of models (M, n, n+m), arrays (M, groups, n)."""
        thetas = np.asarray(theta, dtype=float)
        if not self.groups:
            empty = np.empty((*thetas.shape[:-2], 0, len(self.state_names)))
            return {"fit": empty, "nrmse": empty}
        fit, nrmse = self._packed.scores(thetas.reshape(-1, *thetas.shape[-2:]), segment_samples=self.segment_samples)
        scored = {"fit": np.stack([fit[:, rows].mean(axis=1) for rows in self._group_rows], axis=1),
                  "nrmse": np.stack([nrmse[:, rows].mean(axis=1) for rows in self._group_rows], axis=1)}
        return scored if thetas.ndim == 3 else {key: values[0] for key, values in scored.items()}

    @functools.cached_property
    def _packed(self) -> Trajectories:
        return Trajectories.of([flight for group in self.groups for flight in self.trajectories(group)])

    @functools.cached_property
    def _group_rows(self) -> list[slice]:
        """Where each group's flights are in :attr:`_packed`."""
        counts = [len(self.trajectories(group)) for group in self.groups]
        return [slice(end - count, end) for count, end in zip(counts, np.cumsum(counts), strict=True)]


def validation_set(scenario: Scenario, *, aircraft: Faults | None = None) -> ValidationSet:
    """The validation set of ``scenario``'s plant, condition and excitation for the aircraft with
    the changes ``aircraft`` (default none), flown once per process (module docstring)."""
    flight = dataclasses.replace(scenario.flight, seed=0, duration_s=FLIGHT_S)
    return _validation_set(flight, scenario.timing, scenario.excitation, scenario.pilot, scenario.reference_model,
                           scenario.estimator.input, Faults() if aircraft is None else aircraft)


@functools.lru_cache(maxsize=16)
def _validation_set(flight, timing, excitation, pilot, reference_model, input_form, aircraft) -> ValidationSet:
    base = Scenario()
    scenario = dataclasses.replace(base, flight=flight, timing=timing, excitation=excitation, pilot=pilot,
                                   reference_model=reference_model,
                                   estimator=dataclasses.replace(base.estimator, input=input_form))
    truth = truth_for(scenario)
    dt = timing.dt_s
    flights = tuple(fly_manoeuvre(scenario, truth, m, aircraft=aircraft)
                    for m in manoeuvres(flown_excitation(scenario, truth), dt=dt))
    return ValidationSet(flights=flights, state_names=truth.state_names,
                         segment_samples=max(1, int(round(SEGMENT_S / dt))), dt=dt, aircraft=aircraft)


def fly_manoeuvre(scenario: Scenario, truth: TruthModel, manoeuvre: Manoeuvre, *, aircraft: Faults) -> ValidationFlight:
    """Fly one validation manoeuvre (module docstring) for :data:`FLIGHT_S`."""
    flown = fly_fixed_gains(scenario, truth, kind=manoeuvre.kind, amplitude_deg=manoeuvre.amplitude_deg,
                            period_s=manoeuvre.period_s, band_hz=manoeuvre.band_hz, duration_s=FLIGHT_S,
                            aircraft=aircraft)
    return ValidationFlight(manoeuvre, flown.x, flown.u, flown.end_reason)
