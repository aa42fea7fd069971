"""The loop's monitor: stuck-sensor detection, the innovation gate, change detection, divergence.

It observes what the state filter and the identifier report and *decides*; the loop applies the
decisions (a monitor that wants the parameter covariance opened says so, the loop opens it).

- Gate: a chi-square test on the state filter's normalised innovation squared (n degrees of
  freedom) rejects spikes: ``gate(k)`` is the threshold for sample k, None while the gate is off
  (the first ``gate_after_s`` seconds, when the estimates are still far off, or while suspended).
- Change: spikes are isolated; rejections that keep coming (5 in 10 samples) mean the aircraft
  changed, which the identifier must learn. The parameter covariance is to be opened and the gate
  stands aside, at least ``gate_after_s`` and until the identifier's innovations fit their
  predicted size again (mean normalised innovation squared of the last 10 identifications below
  twice its expected n). Re-armed sooner, the gate refuses exactly the samples that disagree with
  the old model and keeps the estimate near it (after a 50 % aileron failure with the designed
  excitation, b11 settled 10 % off at 1 % of the noise, with every later sample refused).
- Divergence: the identifier's mean normalised innovation squared over 25 identifications above
  ``divergence_nis_factor`` times its expected value n.
- Stuck sensor: a reading that repeats exactly (a noisy sensor never does) for 3 samples while
  the model predicts that state to change by more than half its noise is stuck. Until it moves
  again the channel reads as missing (NaN), so neither the state filter nor the identifier
  absorbs it; no spike test could see it, since a stuck reading stays plausible.
- Stuck surface: a surface whose position reading repeats (to 1e-9 rad: the mean of a running
  sum over the sample rounds) for 3 samples while it is more than 0.5 deg from its (limited)
  command is stuck. The identifier already sees where it is; what
  the loop must stop is the excitation on it, which the aircraft can no longer fly (a rudder stuck
  at 5 deg with the multisine still asking for sideslip tracked at 0.53; with it stopped, 0.185).
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np
import scipy.special

from flightid.compiled import jit
from flightid.testbed.scenario import Monitor as MonitorSettings

#: Identifications over which the mean normalised innovation squared is watched for divergence.
NIS_WINDOW = 25
#: Rejections within the last REJECTION_WINDOW samples that mean a change, not spikes. Spikes on
#: 2 % of each of 4 channels hit 7.8 % of samples: 3 of 10 then come by chance in 4 % of windows
#: (a false change within a minute, which widened the EKF's covariance and doubled its error),
#: 5 of 10 in 0.03 %; a changed aircraft has nearly every sample rejected.
REJECTIONS_FOR_CHANGE = 5
REJECTION_WINDOW = 10


#: After a change the gate waits for this many identifications whose mean NIS is below
#: REARM_NIS_FACTOR times its expected value.
REARM_WINDOW = 10
REARM_NIS_FACTOR = 2.0
#: Exact repeats, while the model predicts a change, that make a reading stuck.
STUCK_SAMPLES = 3
#: A predicted change counts when it exceeds this fraction of the channel's noise sigma.
STUCK_CHANGE_FRACTION = 0.5
#: A surface reading this far from its command (rad), repeating, counts towards stuck.
STUCK_SURFACE_GAP_RAD = math.radians(0.5)
#: Two surface readings this close (rad) repeat: a reading is the mean of a running sum over the
#: sample, whose rounding moves a held surface's by about 1e-14 rad.
SURFACE_REPEAT_RAD = 1e-9


class Screening(NamedTuple):
    """The measurement as the filter and identifier may use it (stuck channels NaN), the channels
    found stuck at this sample, and what to report."""

    y: np.ndarray
    newly_stuck: int = 0
    events: tuple[str, ...] = ()


class FilterDecision(NamedTuple):
    """What the monitor decided after the state filter's step."""

    change_detected: bool = False
    event: str | None = None


_NOTHING = FilterDecision()
_NONE_STUCK = np.zeros(0, dtype=int)


@jit
def any_close(a, b, tolerance):
    """Some entry of ``a`` is within ``tolerance`` of its counterpart in ``b`` (every sample: one
    compiled pass)."""
    for i in range(a.shape[0]):
        if abs(a[i] - b[i]) <= tolerance:
            return True
    return False


class Monitor:
    """Gate, change and divergence monitor of one run (its thresholds from the ``[monitor]`` table)."""

    def __init__(self, settings: MonitorSettings, *, n_states: int, dt: float, noise_std: np.ndarray,
                 state_names: tuple[str, ...], n_inputs: int) -> None:
        self.n_states = n_states
        self.state_names = state_names
        self._change_threshold = STUCK_CHANGE_FRACTION * np.asarray(noise_std, dtype=float)
        self._last_reading = np.full(n_states, np.nan)
        self._repeats = np.zeros(n_states, dtype=int)
        self.stuck = np.zeros(n_states, dtype=bool)
        self._any_stuck = self._any_repeats = False
        p = settings.gate_probability
        self.threshold = float(scipy.special.chdtri(n_states, p)) if p > 0 else None
        self.gate_after_k = int(round(settings.gate_after_s / dt))
        self.divergence_nis = settings.divergence_nis_factor * n_states
        self._recent_rejections: collections.deque[bool] = collections.deque(maxlen=REJECTION_WINDOW)
        self._suspended_until = 0
        self._changed = False                     # suspended until the model fits again
        self._recent_nis: collections.deque[float] = collections.deque(maxlen=NIS_WINDOW)
        self._nis_sum = 0.0
        self._divergence_warned = False
        self._last_surface = np.full(n_inputs, np.nan)
        self._surface_repeats = np.zeros(n_inputs, dtype=int)
        self.surface_stuck = np.zeros(n_inputs, dtype=bool)

    def surfaces(self, *, command: np.ndarray, position: np.ndarray) -> np.ndarray:
        """The surfaces found stuck at this sample (indices; each reported once): the reading
        repeats while it is more than STUCK_SURFACE_GAP_RAD from the command."""
        last, self._last_surface = self._last_surface, position
        if not any_close(position, last, SURFACE_REPEAT_RAD):     # a moving surface: every healthy sample
            if self._surface_repeats.any():
                self._surface_repeats[:] = 0
            return _NONE_STUCK
        held = (np.abs(position - last) <= SURFACE_REPEAT_RAD) & (np.abs(command - position) > STUCK_SURFACE_GAP_RAD)
        self._surface_repeats = np.where(held, self._surface_repeats + 1, 0)
        newly = np.flatnonzero(~self.surface_stuck & (self._surface_repeats >= STUCK_SAMPLES))
        self.surface_stuck[newly] = True
        return newly

    def screen(self, y: np.ndarray, *, predicted_change) -> Screening:
        """Find stuck readings in y(k); ``predicted_change()`` gives the model's x(k|k-1) - x(k-1|k-1)
        (called only when a reading repeats: every sample of a healthy flight takes the fast path)."""
        last, self._last_reading = self._last_reading, y
        if not (self._any_stuck or any_close(y, last, 0.0)):
            if self._any_repeats:
                self._repeats[:] = 0
                self._any_repeats = False
            return Screening(y)
        repeated = y == last                                     # (NaN never equals itself)
        moving = np.abs(predicted_change()) > self._change_threshold
        self._repeats = np.where(repeated, self._repeats + moving, 0)
        self._any_repeats = bool(self._repeats.any())
        events = [f"{self.state_names[i]} sensor moving again" for i in np.flatnonzero(self.stuck & ~repeated)]
        self.stuck &= repeated
        newly = np.flatnonzero(~self.stuck & (self._repeats >= STUCK_SAMPLES))
        events += [f"{self.state_names[i]} sensor stuck at {y[i]:.4g} while the model predicts change: treated as "
                   "missing" for i in newly]
        self.stuck[newly] = True
        self._any_stuck = bool(self.stuck.any())
        return Screening(np.where(self.stuck, np.nan, y), len(newly), tuple(events))

    def gate(self, k: int) -> float | None:
        """The state filter's gate on the normalised innovation squared at sample k (None: off)."""
        if self._changed or k < max(self.gate_after_k, self._suspended_until):
            return None
        return self.threshold

    def after_filter(self, k: int, *, rejected: bool) -> FilterDecision:
        """Watch the gate's rejections; a burst of them is a change of the aircraft."""
        self._recent_rejections.append(rejected)
        if not (rejected and sum(self._recent_rejections) >= REJECTIONS_FOR_CHANGE):
            return _NOTHING
        self._suspended_until = k + self.gate_after_k
        self._changed = True
        self._recent_rejections.clear()
        self._recent_nis.clear()
        self._nis_sum = 0.0
        return FilterDecision(True, "persistent large innovations: change suspected, gate suspended, "
                                    "parameter covariance opened")

    def after_identification(self, nis: float) -> str | None:
        """Watch the identifier's innovations; the event text when divergence is first suspected."""
        if len(self._recent_nis) == NIS_WINDOW:
            self._nis_sum -= self._recent_nis[0]
        self._recent_nis.append(nis)
        self._nis_sum += nis
        mean_nis = self._nis_sum / len(self._recent_nis)
        if self._changed and len(self._recent_nis) >= REARM_WINDOW:
            recent = list(self._recent_nis)[-REARM_WINDOW:]
            self._changed = sum(recent) / REARM_WINDOW > REARM_NIS_FACTOR * self.n_states
        if len(self._recent_nis) == NIS_WINDOW and mean_nis > self.divergence_nis and not self._divergence_warned:
            self._divergence_warned = True
            return (f"estimator innovations {mean_nis / self.n_states:.1f} x their predicted size: "
                    "divergence suspected")
        if mean_nis <= self.divergence_nis:
            self._divergence_warned = False
        return None
