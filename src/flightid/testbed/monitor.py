"""The loop's monitor: the innovation gate, change detection and the divergence watch.

It observes what the state filter and the identifier report and *decides*; the loop applies the
decisions (a monitor that wants the parameter covariance opened says so, the loop opens it).

- Gate: a chi-square test on the state filter's normalised innovation squared (n degrees of
  freedom) rejects spikes: ``gate(k)`` is the threshold for sample k, None while the gate is off
  (the first ``gate_after_s`` seconds, when the estimates are still far off, or while suspended).
- Change: spikes are isolated; rejections that keep coming (3 in 10 samples) mean the aircraft
  changed, which the identifier must learn. The gate stands aside for ``gate_after_s`` and the
  parameter covariance is to be opened.
- Divergence: the identifier's mean normalised innovation squared over 25 identifications above
  ``divergence_nis_factor`` times its expected value n.
"""

from __future__ import annotations

import collections
from typing import NamedTuple

import scipy.special

from flightid.testbed.scenario import Monitor as MonitorSettings

#: Identifications over which the mean normalised innovation squared is watched for divergence.
NIS_WINDOW = 25
#: Rejections within the last REJECTION_WINDOW samples that mean a change, not spikes.
REJECTIONS_FOR_CHANGE = 3
REJECTION_WINDOW = 10


class FilterDecision(NamedTuple):
    """What the monitor decided after the state filter's step."""

    change_detected: bool = False
    event: str | None = None


_NOTHING = FilterDecision()


class Monitor:
    """Gate, change and divergence monitor of one run (its thresholds from the ``[monitor]`` table)."""

    def __init__(self, settings: MonitorSettings, *, n_states: int, dt: float) -> None:
        self.n_states = n_states
        p = settings.gate_probability
        self.threshold = float(scipy.special.chdtri(n_states, p)) if p > 0 else None
        self.gate_after_k = int(round(settings.gate_after_s / dt))
        self.divergence_nis = settings.divergence_nis_factor * n_states
        self._recent_rejections: collections.deque[bool] = collections.deque(maxlen=REJECTION_WINDOW)
        self._suspended_until = 0
        self._recent_nis: collections.deque[float] = collections.deque(maxlen=NIS_WINDOW)
        self._divergence_warned = False

    def gate(self, k: int) -> float | None:
        """The state filter's gate on the normalised innovation squared at sample k (None: off)."""
        return self.threshold if k >= max(self.gate_after_k, self._suspended_until) else None

    def after_filter(self, k: int, *, rejected: bool) -> FilterDecision:
        """Watch the gate's rejections; a burst of them is a change of the aircraft."""
        self._recent_rejections.append(rejected)
        if not (rejected and sum(self._recent_rejections) >= REJECTIONS_FOR_CHANGE):
            return _NOTHING
        self._suspended_until = k + self.gate_after_k
        self._recent_rejections.clear()
        return FilterDecision(True, "persistent large innovations: change suspected, gate suspended, "
                                    "parameter covariance opened")

    def after_identification(self, nis: float) -> str | None:
        """Watch the identifier's innovations; the event text when divergence is first suspected."""
        self._recent_nis.append(nis)
        mean_nis = sum(self._recent_nis) / len(self._recent_nis)
        if len(self._recent_nis) == NIS_WINDOW and mean_nis > self.divergence_nis and not self._divergence_warned:
            self._divergence_warned = True
            return (f"estimator innovations {mean_nis / self.n_states:.1f} x their predicted size: "
                    "divergence suspected")
        if mean_nis <= self.divergence_nis:
            self._divergence_warned = False
        return None
