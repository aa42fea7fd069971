"""The closed loop: identify on-line, adapt the model-following controller, fly.

One sample every T (paper section 8.2, DESIGN "data flow"), as stages with one direction of data::

    measure    y(k) = x(k) + eta(k), sensor faults                  eq. 2
    monitor    gate for the state filter; after it, change detection (a decision)
    filter     xh(k) = state filter on (Ah, Bh)                      eq. 24
    identify   every ell samples: identifier.update                  eqs. 9, 14, 15 (21, 25-28)
    adapt      every adaptation period: controller.adapt             Alag-Kaufman gains from (Ah, Bh)
    control    u(k) = u1 + u2 = F_x x_m + F_u u_m + K (x_m - xh), surface limits
    record     a frozen SampleRecord to every observer
    fly        x(k+1) = plant.step(u(k)),  x_m(k+1) = A_m x_m + B_m u_m

The collaborators are built by :func:`~flightid.testbed.parts.loop_parts` from the scenario;
each is a strategy with one job that returns values, and the loop applies them.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.arrays import read_only
from flightid.compiled import affine, is_positive_definite, jit
from flightid.errors import EstimatorError, FlightIdError, InputError
from flightid.testbed import interruption
from flightid.testbed.parts import LoopParts, history_columns, loop_parts
from flightid.testbed.plants import Plant
from flightid.testbed.records import (
    Counts,
    Event,
    RunResult,
    SampleRecord,
    dispatch_substeps,
    substep_listeners,
)
from flightid.testbed.scenario import Scenario
from flightid.testbed.sensitivity import sensitive_parameters

#: Estimator faults (a failed factorisation, a lost covariance) survived by a reset before the run ends.
MAX_ESTIMATOR_RESETS = 10
#: On a detected change, each parameter's standard deviation grows by this fraction of its value
#: (plus ``CHANGE_INFLATION_FLOOR``).
CHANGE_INFLATION = 0.2
CHANGE_INFLATION_FLOOR = 1e-3
#: ``end_reason`` of a run stopped by Ctrl-C or SIGTERM.
INTERRUPTED = "interrupted"


class ClosedLoop:
    """One run of a scenario, stepped sample by sample; observers receive a record of every sample.

    Parameters
    ----------
    scenario : Scenario
    truth, plant, noise : optional
        See :func:`loop_parts`.
    """

    def __init__(self, scenario: Scenario, *, truth: TruthModel | None = None, plant: Plant | None = None,
                 noise: np.ndarray | None = None) -> None:
        self.parts = parts = loop_parts(
            scenario, truth=truth, plant=plant, noise=noise,
            # (the sensitive parameters cost a short flight: only where the excitation waits for them)
            sensitive=sensitive_parameters(scenario) if scenario.excitation.until_identified else ())
        self.scenario, self.truth, self.plant = scenario, parts.truth, parts.plant
        self.columns = history_columns(parts.truth, parts.structure.names)
        self._flown = False

    def run(self, *, observers: tuple = (), progress: Callable[[int, int], None] | None = None) -> RunResult:
        """Fly the scenario to its end (or until the plant, an estimator fault or Ctrl-C stops it).
        A loop flies once: its plant, monitor and faults carry the run's state."""
        if self._flown:
            raise InputError("this ClosedLoop has flown: make a new one (or call run_scenario) for another run")
        self._flown = True
        started = time.perf_counter()
        run = _Run(self.parts, self.columns, observers)
        completed, end_reason = run.fly(progress)
        return RunResult(
            scenario=self.scenario, truth=self.truth, structure=self.parts.structure,
            true_parameters=self.parts.true_parameters, columns=self.columns,
            history=run.history[: run.counts.samples], counts=dataclasses.replace(run.counts),
            estimator_options={"method": self.scenario.estimator.method, **self.parts.identifier.options},
            completed=completed, end_reason=end_reason, final_estimate=run.estimate, events=list(run.events),
            wall_time_s=time.perf_counter() - started,
        )


class _Run:
    """The mutable state of one run and its stages (what :class:`ClosedLoop` steps)."""

    def __init__(self, parts: LoopParts, columns: list[str], observers) -> None:
        self.parts, self.observers = parts, tuple(observers)
        self.dt = parts.scenario.timing.dt_s
        self.n_samples = parts.scenario.n_samples
        self.history = np.full((self.n_samples + 1, len(columns)), np.nan)
        self.counts = Counts()
        self.events: list[Event] = []
        self.on_substep = dispatch_substeps(substep_listeners(self.observers))
        self.estimate = parts.initial_estimate
        self._std_of = self._std_value = None
        self._noise_var = parts.state_filter.noise_std**2
        self.input_form = parts.scenario.estimator.input
        self._no_input = np.full(len(parts.truth.input_names), np.nan)    # row 0: no sample has ended yet

    # ------------------------------------------------------------------ the sample loop
    def fly(self, progress) -> tuple[bool, str]:
        p, dt, n = self.parts, self.dt, self.n_samples
        x = p.plant.model_state()
        x_model = np.zeros(x.shape[0])
        y = p.faults.measure(x + p.noise[0], 0)
        # x(0|0) is y(0) itself: all of eta(0) in it (gain I).
        state = dataclasses.replace(p.state_filter.initial(x0=np.where(np.isfinite(y), y, 0.0)), gain=np.eye(len(y)))
        onsets = sorted(p.scenario.faults.events())     # told to observers when they happen
        gains = self._adapt(None)
        y_previous = u_previous = y_used = x_previous = cross_previous = None
        identify_every, adapt_every = p.identifier.ell, p.scenario.timing.adaptation_every
        adapt_from = p.scenario.timing.adaptation_start_s
        tracked = p.truth.state_names.index(p.scenario.axis.tracked_state)
        experiment = p.experiment
        reads_cross = p.identifier.reads_input_noise_cross_covariance
        k = 0
        try:
            for k in range(n + 1):
                time_s = k * dt
                if interruption.requested():          # Ctrl-C or SIGTERM: stop at this sample boundary
                    self._event(time_s, "run interrupted")
                    return False, INTERRUPTED
                while onsets and onsets[0][0] <= time_s + 1e-9:
                    self._event(time_s, onsets.pop(0)[1])
                updates = self.estimate.updates
                if k > 0:
                    y, y_used, state = self._measure_and_filter(k, x, u_previous, state)
                    if k % identify_every == 0:
                        self._identify(k, y_previous, u_previous, y_used, cross_previous)
                        if experiment.watching and self.estimate.updates > updates:   # a pair absorbed
                            self._watch_experiment(k, x_previous, u_previous)
                    if k % adapt_every == 0 and time_s >= adapt_from:
                        gains = self._adapt(gains, time_s)
                excitation = experiment.signal[k]
                u_model = p.pilot[k] + excitation if experiment.at_reference else p.pilot[k]
                # The loop's own arrays, right by construction: no argument checks on every sample.
                command = p.controller.command(gains, x_plant=state.x, x_model=x_model, u_model=u_model,
                                               excitation=None if experiment.at_reference else excitation,
                                               check_inputs=False)
                applied = p.faults.actuate(command.u, k)
                saturated = any(command.saturated.tolist())
                if saturated:
                    self.counts.saturated_samples += 1
                identified = self.estimate.updates > updates
                np.concatenate([[time_s], x, y, state.x, x_model, p.pilot[k], excitation, applied,
                                self._no_input if u_previous is None else u_previous, command.saturated,
                                [identified], self.estimate.q, self._std()], out=self.history[k])
                self.counts.samples += 1
                if self.observers:                            # (a record costs a few us: only when watched)
                    record = SampleRecord(k, time_s, read_only(self.history[k]), saturated, identified,
                                          self.estimate.q, float(x[tracked] - x_model[tracked]))
                    for observer in self.observers:
                        observer.on_sample(record)
                if progress is not None:
                    progress(k, n)
                if k == n:
                    break
                if reads_cross and (k + 1) % identify_every == 0:    # u(k) starts the next identified pair
                    cross_previous = self._input_noise_cross_covariance(gains, state, command, k)
                y_previous, x_previous = (y_used if k > 0 else y), state.x
                x = p.plant.step(surfaces_rad=applied, on_substep=self.on_substep)
                # u(k): the input of the pair (k, k+1), as the identifier is given it.
                u_previous = p.faults.surface_reading(deflection=p.plant.deflection, command=command.u, k=k,
                                                      form=self.input_form)
                for surface in p.monitor.surfaces(command=command.u, position=u_previous):
                    self._surface_stuck(k, surface, u_previous)
                x_model = p.reference.step(x_model, u_model, check_inputs=False)
                if p.plant.end_reason:
                    self._event(time_s + dt, f"run ended: {p.plant.end_reason}")
                    return False, p.plant.end_reason
        except KeyboardInterrupt:
            return False, INTERRUPTED
        except FlightIdError as error:
            reason = f"{type(error).__name__} at t = {k * dt:.1f} s: {error}"
            self._event(k * dt, reason)
            return False, reason
        return True, "completed"

    # ------------------------------------------------------------------ stages
    def _measure_and_filter(self, k: int, x, u_previous, state):
        """Measure, screen for stuck sensors, run the gated state filter (24) and apply the monitor's
        decisions.

        Returns (the reading y(k) as the sensors gave it, the y the identifier may use, the new
        state estimate).
        """
        p = self.parts
        reading = p.faults.measure(x + p.noise[k], k)
        A, B = self.estimate.A, self.estimate.B
        screening = p.monitor.screen(reading, predicted_change=lambda: affine(A, state.x, B, u_previous) - state.x)
        self.counts.stuck_detections += screening.newly_stuck
        for text in screening.events:
            self._event(k * self.dt, text)
        y = screening.y
        new = p.state_filter.update(state, A=A, B=B, u_previous=u_previous, y=y, gate=p.monitor.gate(k),
                                    check_inputs=False)
        rejected = new.rejected > state.rejected
        decision = p.monitor.after_filter(k, rejected=rejected)
        if decision.change_detected:
            self.counts.change_detections += 1
            self.estimate = self.estimate.widened(relative_std=CHANGE_INFLATION, absolute_std=CHANGE_INFLATION_FLOOR)
            self._event(k * self.dt, decision.event)
        if new.skipped > state.skipped or new.partial > state.partial:   # a dropout or a stuck sensor
            self.counts.missing_measurements += 1
        if rejected:
            # A gated-out sample is as good as missing for the identifier too.
            self.counts.rejected_measurements += 1
            return reading, np.full_like(y, np.nan), new
        return reading, y, new

    def _identify(self, k: int, y_previous, u_previous, y_used, cross) -> None:
        """One identification, with the estimator-fault reset and the divergence watch."""
        p, good = self.parts, self.estimate
        try:
            self.estimate = p.identifier.update(good, y=y_previous, u=u_previous, y_next=y_used,
                                                input_noise_cross_covariance=cross)
            # (update raises on non-finite values itself.)
            fault = None if is_positive_definite(self.estimate.P) else "covariance not positive definite"
        except EstimatorError as error:
            fault = str(error).split(":")[0]
        self.counts.identifications += 1
        self.counts.skipped_samples += self.estimate.skipped - good.skipped
        if fault:
            self.counts.estimator_resets += 1
            if self.counts.estimator_resets > MAX_ESTIMATOR_RESETS:
                raise EstimatorError(f"more than {MAX_ESTIMATOR_RESETS} estimator faults, the last: {fault}")
            self.estimate = dataclasses.replace(good, P=good.P * 10.0)
            self._event(k * self.dt, f"estimator fault ({fault}): reset to the last good estimate")
        nis = self.estimate.diagnostics.get("nis") if self.estimate.updates > good.updates else None
        if nis is not None and math.isfinite(nis):
            warning = p.monitor.after_identification(nis)
            if warning:
                self.counts.divergence_warnings += 1
                self._event(k * self.dt, warning)

    def _input_noise_cross_covariance(self, gains, state, command, k: int) -> np.ndarray:
        """E{u(k) eta(k)^T} = -K Ks(k) R: the feedback carries the filter's share of eta(k) into u(k)
        (docs/closed_loop_bias.md); nothing of it on a clipped surface or one whose reading does not
        follow its command (a stuck rudder)."""
        ignored = command.saturated | ~self.parts.faults.follows_command(k)
        return feedback_noise_covariance(gains.feedback, state.gain, self._noise_var, ignored)

    def _surface_stuck(self, k: int, surface: int, position) -> None:
        self.counts.stuck_surface_detections += 1
        name = self.parts.truth.input_names[surface]
        stopped = self.parts.experiment.stop_input(k, surface)
        self._event(k * self.dt, f"{name} stuck at {math.degrees(position[surface]):.3g} deg, away from its command"
                    + (": its excitation stopped" if stopped else ""))

    def _watch_experiment(self, k: int, x_previous, u_previous) -> None:
        event = self.parts.experiment.after_identification(k, phi_estimated=np.concatenate((x_previous, u_previous)),
                                                           q=self.estimate.q)
        if event:
            self._event(k * self.dt, event)

    def _std(self) -> np.ndarray:
        """sqrt(diag P) of the current estimate (computed once per estimate)."""
        if self._std_of is not self.estimate:
            self._std_of, self._std_value = self.estimate, np.sqrt(np.diagonal(self.estimate.P))
        return self._std_value

    def _adapt(self, gains, time_s: float = 0.0):
        """Controller gains from the latest estimate (the previous ones kept when refused; an event
        where a run of refusals starts and where it ends)."""
        refusing = gains is not None and gains.kept_previous
        gains = self.parts.controller.adapt(A_hat=self.estimate.A, B_hat=self.estimate.B, previous=gains)
        self.counts.adaptations += 1
        if gains.kept_previous:
            self.counts.kept_previous_gains += 1
            if not refusing:
                self._event(time_s, f"adaptation keeps the previous gains: {gains.reason}")
        elif refusing:
            self._event(time_s, "adaptation resumed")
        return gains

    def _event(self, time_s: float, text: str) -> None:
        event = Event(time_s, text)
        self.events.append(event)
        for observer in self.observers:
            observer.on_event(event)


@jit
def feedback_noise_covariance(K, Ks, noise_var, ignored):
    """E{u eta^T} = -K Ks R (m, n) for R = diag(noise_var), zero on the rows of the ``ignored``
    inputs (clipped, or read elsewhere than commanded) (as loops: every other sample)."""
    m, n = K.shape
    out = np.zeros((m, n))
    for i in range(m):
        if ignored[i]:
            continue
        for j in range(n):
            total = 0.0
            for l in range(n):
                total += K[i, l] * Ks[l, j]
            out[i, j] = -total * noise_var[j]
    return out


def run_scenario(scenario: Scenario, *, truth: TruthModel | None = None, observers: tuple = (),
                 progress: Callable[[int, int], None] | None = None, noise: np.ndarray | None = None) -> RunResult:
    """Fly ``scenario`` once and return its :class:`~flightid.testbed.records.RunResult` (the library
    entry point of ``flightid fly``)."""
    return ClosedLoop(scenario, truth=truth, noise=noise).run(observers=observers, progress=progress)
