"""What the closed loop hands out: a frozen record per sample, event and count values, the run's result.

Observers (the run folder, telemetry, progress) receive :class:`SampleRecord` values and
:class:`Event` values, never the loop itself.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from flightid.aircraft.flight import AircraftState
from flightid.aircraft.truth_model import TruthModel
from flightid.identification.base import ParameterEstimate
from flightid.identification.structure import ParameterStructure
from flightid.testbed.scenario import Scenario

#: Roll-rate tracking is scored after this time (the paper: "reasonable after 15 s").
TRACKING_START_S = 15.0


class SampleRecord(NamedTuple):
    """One sample of the closed loop, as observers see it (a value).

    Attributes
    ----------
    k : int
        Sample index; ``time_s = k T``.
    time_s : float
    row : ndarray
        The history row (read-only), in the order of :attr:`RunResult.columns`.
    saturated : bool
        Some surface command was clipped at its limit.
    identified : bool
        An identification happened at this sample (``parameters`` is new).
    parameters : ndarray (p,)
        The current estimate of the unknowns (read-only).
    tracking_error : float
        The tracked rate (roll rate; pitch rate on the longitudinal axis) of the aircraft minus the
        reference model's [rad/s].
    """

    k: int
    time_s: float
    row: np.ndarray
    saturated: bool
    identified: bool
    parameters: np.ndarray
    tracking_error: float


class Event(NamedTuple):
    """Something the loop noticed or did, at a simulated time."""

    time_s: float
    text: str


class Observer(Protocol):
    """What a recorder or a telemetry link is told; ``on_substep`` (the full aircraft state at the
    plant's own rate, for telemetry) is optional: the plant computes those states only for
    observers that have it."""

    def on_sample(self, record: SampleRecord) -> None: ...
    def on_event(self, event: Event) -> None: ...


def substep_listeners(observers) -> list:
    """The ``on_substep`` methods of the observers that have one."""
    return [observer.on_substep for observer in observers if hasattr(observer, "on_substep")]


def dispatch_substeps(listeners):
    """One callable for the plant that passes each :class:`AircraftState` to every listener (or None)."""
    if not listeners:
        return None

    def dispatch(state: AircraftState) -> None:
        for listener in listeners:
            listener(state)

    return dispatch


@dataclass
class Counts:
    """What happened how often in one run (``summary.json`` ``counts``)."""

    samples: int = 0
    identifications: int = 0
    adaptations: int = 0
    kept_previous_gains: int = 0
    saturated_samples: int = 0
    skipped_samples: int = 0
    missing_measurements: int = 0
    rejected_measurements: int = 0
    estimator_resets: int = 0
    divergence_warnings: int = 0
    change_detections: int = 0
    stuck_detections: int = 0
    stuck_surface_detections: int = 0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


@dataclass
class RunResult:
    """What one run produced: histories (time, signal) with their column names, and counts.

    ``history`` has one row per sample, columns named in ``columns``; ``final_estimate`` is the
    identifier's last estimate (its covariance too).
    """

    scenario: Scenario
    truth: TruthModel
    structure: ParameterStructure
    true_parameters: np.ndarray
    columns: list[str]
    history: np.ndarray
    counts: Counts
    estimator_options: dict
    completed: bool
    end_reason: str
    final_estimate: ParameterEstimate
    events: list[Event] = field(default_factory=list)
    wall_time_s: float = 0.0
    #: Figures computed from this run by the evidence (its evaluation), kept so each is computed once.
    figures: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self.structure.names

    def column(self, name: str) -> np.ndarray:
        return self.history[:, self.columns.index(name)]

    @property
    def identified_any(self) -> bool:
        """Whether the identifier absorbed a pair (an early Ctrl-C may end a run before it does)."""
        return bool(np.any(self.column("identified")[1:] > 0))

    @property
    def final_parameters(self) -> np.ndarray:
        """The last estimate (NaN when the run was stopped before its first sample)."""
        if not len(self.history):
            return np.full(len(self.parameter_names), np.nan)
        return self.history[-1, [self.columns.index(n) for n in self.parameter_names]]

    def summary(self) -> dict:
        """The run's own figures: the keys of ``summary.json`` but the scores of its identification
        (:func:`flightid.evidence.evaluation.scored_summary` adds them)."""
        final, true = self.final_parameters, self.true_parameters
        time_s = self.column("time_s")
        after = time_s >= TRACKING_START_S
        tracked = self.scenario.axis.tracked_state
        model = self.column(f"model_{tracked}")
        error_rms = _rms((self.column(f"true_{tracked}") - model)[after])
        model_rms = _rms(model[after])
        saturated = self.history[:, [self.columns.index(c) for c in self.columns if c.startswith("saturated_")]]
        return {
            "completed": self.completed,
            "end_reason": self.end_reason,
            "estimator": self.scenario.estimator.method,
            "estimator_options": self.estimator_options,
            "plant": self.scenario.flight.plant,
            "duration_s": float(time_s[-1]) if len(time_s) else 0.0,
            "requested_duration_s": self.scenario.flight.duration_s,
            "seed": self.scenario.flight.seed,
            "noise_std_deg": [s * self.scenario.noise.scale for s in self.scenario.noise.std],
            "condition": self.truth.condition.to_dict(),
            "parameters": {
                "names": list(self.parameter_names),
                "true": true.tolist(),
                "final": final.tolist(),
                "relative_error": (np.abs(final - true) / np.abs(true)).tolist(),
            },
            "identification": {},
            "excitation": {"kind": self.scenario.excitation.kind, "enters": self.scenario.excitation.enters},
            "axis": self.truth.axis,
            "tracking": {
                "state": tracked,
                "rms_error_after_15s": error_rms,
                "model_rms": model_rms,
                "relative_rms_error_after_15s": error_rms / model_rms if model_rms else None,
            },
            "saturation_fraction": float(np.mean(saturated.any(axis=1))) if len(saturated) else 0.0,
            "counts": self.counts.as_dict(),
            "events": [{"time_s": event.time_s, "text": event.text} for event in self.events],
            "wall_time_s": self.wall_time_s,
        }


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if len(values) else None
