"""Many runs of one scenario on the linear plant, stepped together: every run's sample k at once.

A campaign or a study on the linear plant flies one scenario over many seeds; only the noise
differs from run to run, so the pilot, the excitation and the reference model are the same for
all, and every other stage of :mod:`flightid.testbed.loop` applies the same equations to arrays
with a leading run axis (:mod:`flightid.testbed.batch_kernels` calls the single run's own
compiled kernels run by run in one call). The Python cost of a stage is paid once per sample
for the whole batch, which is what made the single-run loop slow on a plant that is one 4 x 4
product.

Each run's history, counts and events are the ones :func:`~flightid.testbed.loop.run_scenario`
gives for its seed (the MV runs to the bit, the WLS runs to rounding: their update is numpy
arithmetic over the run axis). What the batch does not step, :func:`why_not_batched` names, and
those runs fly one by one; so does any run that meets a branch the batch leaves to the single
loop (a stuck reading, a missing reading or a filter covariance that is not positive definite,
an estimator fault, a state that is no longer finite): it is flown again on its own from the
start, and its result is that flight's. Gate rejections, change detection and the divergence
watch are stepped in the batch. The batch checks for Ctrl-C only
between batches: a caller that wants to stop sooner gives smaller ones.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.control.lqr import DOUBLING_MAX_ITERATIONS, DOUBLING_TOLERANCE
from flightid.control.model_following import ControllerGains, ModelFollowingController
from flightid.errors import InputError
from flightid.identification.base import EstimatorError, ParameterEstimate, innovation_diagnostics, regression_step
from flightid.identification.kernels import _NO_CROSS, _NO_T
from flightid.identification.least_squares import WeightedLeastSquares
from flightid.identification.minimum_variance import MinimumVariance
from flightid.identification.state_filter import REJECTED, UPDATED
from flightid.identification.structure import regression_terms
from flightid.testbed import batch_kernels as kernels
from flightid.testbed.loop import CHANGE_INFLATION, CHANGE_INFLATION_FLOOR, run_scenario
from flightid.testbed.monitor import (
    NIS_WINDOW,
    REARM_NIS_FACTOR,
    REARM_WINDOW,
    REJECTION_WINDOW,
    REJECTIONS_FOR_CHANGE,
)
from flightid.testbed.parts import history_columns, loop_parts, measurement_noise, truth_for
from flightid.testbed.records import Counts, Event, RunResult
from flightid.testbed.scenario import Scenario

__all__ = ["run_batch", "why_not_batched"]


def why_not_batched(scenario: Scenario) -> str | None:
    """Why the runs of ``scenario`` cannot be stepped together (None when they can)."""
    if scenario.flight.plant != "linear":
        return f"the {scenario.flight.plant} plant flies one aircraft per run"
    if scenario.faults.any:
        return "faults act run by run"
    if scenario.excitation.until_identified:
        return "an excitation that waits for the bounds stops at a different sample in each run"
    parts = loop_parts(scenario)
    identifier = parts.identifier
    if type(identifier) is MinimumVariance:
        if not (identifier.compiled and identifier.config.second_moment == "conditional"
                and not identifier.estimate_noise):
            return "MV is batched in its compiled form, with the conditional second moment and the noise known"
    elif type(identifier) is not WeightedLeastSquares:
        return f"the {scenario.estimator.method} identifier updates one run at a time"
    if type(parts.controller) is not ModelFollowingController:
        return f"the {scenario.controller.law} controller adapts one run at a time"
    return None


def run_batch(scenarios: list[Scenario], *, truth: TruthModel | None = None) -> list[RunResult]:
    """Fly ``scenarios``, which may differ only in their seed, and return their results in order:
    stepped together where :func:`why_not_batched` allows, else one by one."""
    if not scenarios:
        return []
    base = scenarios[0]
    truth = truth if truth is not None else truth_for(base)
    if why_not_batched(base) is not None:
        return [run_scenario(scenario, truth=truth) for scenario in scenarios]
    unseeded = base.replace(flight={"seed": 0})
    for scenario in scenarios[1:]:
        if scenario.replace(flight={"seed": 0}) != unseeded:
            raise InputError("run_batch: the scenarios of a batch may differ only in flight.seed")
    batch = _Batch(scenarios, truth)
    batch.fly()
    return [run_scenario(scenario, truth=truth) if batch.fallback[r] else batch.result(r)
            for r, scenario in enumerate(scenarios)]


class _Batch:
    """The state of R runs and the loop's stages over them (:class:`flightid.testbed.loop._Run`'s, batched)."""

    def __init__(self, scenarios: list[Scenario], truth: TruthModel) -> None:
        self.scenarios = scenarios
        self.parts = parts = loop_parts(scenarios[0], truth=truth)
        self.truth, self.structure = truth, parts.structure
        self.columns = history_columns(truth, parts.structure.names)
        R, n, m, p = len(scenarios), truth.A.shape[0], truth.B.shape[1], parts.structure.n_unknowns
        self.R, self.n, self.m, self.p = R, n, m, p
        self.dt, self.n_samples = parts.scenario.timing.dt_s, parts.scenario.n_samples
        self.noise = np.stack([measurement_noise(s, n_states=n) for s in scenarios])
        self.history = np.full((R, self.n_samples + 1, len(self.columns)), np.nan)
        self.live = np.ones(R, dtype=bool)          # False: flown again on its own (module docstring)
        self.fallback = np.zeros(R, dtype=bool)
        self.counts = {field.name: np.zeros(R, dtype=np.int64) for field in dataclasses.fields(Counts)}
        self.events: list[list[Event]] = [[] for _ in range(R)]
        start = parts.initial_estimate
        self.q, self.P = np.repeat(start.q[None], R, 0), np.repeat(start.P[None], R, 0)
        self.updates, self.skipped = np.zeros(R, dtype=np.int64), np.zeros(R, dtype=np.int64)
        self.innovation, self.nis = np.full((R, n), np.nan), np.full(R, np.nan)
        self.A_hat, self.B_hat = np.repeat(start.A[None], R, 0), np.repeat(start.B[None], R, 0)
        monitor = parts.monitor
        self.gate_threshold = math.inf if monitor.threshold is None else monitor.threshold
        self.rejections = np.zeros((R, REJECTION_WINDOW), dtype=bool)
        self.changed, self.suspended_until = np.zeros(R, dtype=bool), np.zeros(R, dtype=np.int64)
        self.recent_nis = np.zeros((R, NIS_WINDOW))
        self.nis_count, self.nis_next = np.zeros(R, dtype=np.int64), np.zeros(R, dtype=np.int64)
        self.nis_sum, self.divergence_warned = np.zeros(R), np.zeros(R, dtype=bool)

    # ------------------------------------------------------------------ the sample loop
    def fly(self) -> None:
        p, dt, N, R, n, m = self.parts, self.dt, self.n_samples, self.R, self.n, self.m
        started = time.perf_counter()
        x = np.repeat(p.plant.model_state()[None], R, 0)
        x_model = np.zeros(n)
        y = x + self.noise[:, 0]
        x_hat = np.where(np.isfinite(y), y, 0.0)
        P_filter = np.repeat(p.state_filter.initial(x0=x_hat[0]).P[None], R, 0)
        filter_gain = np.repeat(np.eye(n)[None], R, 0)              # x(0|0) is y(0): gain I
        gains = self._adapt_first()
        last_reading = np.full((R, n), np.nan)
        y_previous = u_previous = y_used = cross_previous = None
        ell, adapt_every = p.identifier.ell, p.scenario.timing.adaptation_every
        adapt_from = p.scenario.timing.adaptation_start_s
        experiment, pilot = p.experiment, p.pilot
        limits = p.controller._limits
        no_input = np.full((R, m), np.nan)
        law, saturated = np.empty((R, 4, m)), np.empty((R, m), dtype=bool)
        for k in range(N + 1):
            time_s = k * dt
            updates = self.updates.copy()
            if k > 0:
                y = x + self.noise[:, k]
                self._to_single(np.any(y == last_reading, axis=1))       # a stuck reading: the monitor's screening
                last_reading = y
                y_used, x_hat, P_filter, filter_gain = self._filter(k, x_hat, P_filter, u_previous, y)
                if k % ell == 0:
                    self._identify(k, y_previous, u_previous, y_used, cross_previous)
                if k % adapt_every == 0 and time_s >= adapt_from:
                    self._adapt(gains, time_s)
            excitation = experiment.signal[k]
            u_model = pilot[k] + excitation if experiment.at_reference else pilot[k]
            kernels.control_runs(*gains, x_hat, x_model, u_model,
                                 p.controller._no_excitation if experiment.at_reference else excitation, limits,
                                 self.live, law, saturated)
            applied = law[:, 3]
            self.counts["saturated_samples"] += saturated.any(axis=1)
            identified = self.updates > updates
            row = self.history[:, k]
            for start, block in self._row_blocks(time_s, x, y, x_hat, x_model, pilot[k], excitation, applied,
                                                 no_input if u_previous is None else u_previous, saturated,
                                                 identified):
                row[:, start:start + block.shape[-1]] = block
            self.counts["samples"] += 1
            if k == N:
                break
            if (k + 1) % ell == 0:
                cross_previous = np.zeros((R, m, n))
                kernels.cross_runs(gains[2], filter_gain, p.state_filter.noise_std**2, saturated, self.live,
                                   cross_previous)
            y_previous = y_used if k > 0 else y
            u_previous = applied.copy()                        # (law is overwritten next sample)
            # x(k+1) = A x(k) + B u(k) (eq. 1) as stacked products: numpy's matmul computes each
            # run's as its own A @ x, so the plant's rounding is the single loop's to the bit.
            x = (np.matmul(self.truth.A, x[..., None]) + np.matmul(self.truth.B, u_previous[..., None]))[..., 0]
            self._to_single(~np.isfinite(x).all(axis=1))
            x_model = p.reference.step(x_model, u_model, check_inputs=False)
        self.wall_time_s = (time.perf_counter() - started) / R

    def _row_blocks(self, time_s, x, y, x_hat, x_model, pilot, excitation, applied, u_previous, saturated,
                    identified):
        """(first column, values) of a sample's history row, in the order of ``history_columns``."""
        blocks = [np.full((self.R, 1), time_s), x, y, x_hat, np.broadcast_to(x_model, x.shape),
                  np.broadcast_to(pilot, applied.shape), np.broadcast_to(excitation, applied.shape), applied,
                  u_previous, saturated, identified[:, None], self.q, np.sqrt(np.diagonal(self.P, axis1=1, axis2=2))]
        start = 0
        for block in blocks:
            yield start, block
            start += block.shape[-1]

    def _to_single(self, which: np.ndarray) -> None:
        """Leave the runs ``which`` to the single loop."""
        if which.any():
            self.fallback |= which
            self.live &= ~which

    # ------------------------------------------------------------------ stages
    def _filter(self, k: int, x_hat, P_filter, u_previous, y):
        """The gated state filter (24) and the monitor's watch of its rejections."""
        p, R, n = self.parts, self.R, self.n
        gate = np.where(self.changed | (k < np.maximum(p.monitor.gate_after_k, self.suspended_until)), math.inf,
                        self.gate_threshold)
        x_new, P_new, K_new = np.empty((R, n)), np.empty((R, n, n)), np.empty((R, n, n))
        outcome = np.full(R, UPDATED, dtype=np.int64)
        kernels.filter_runs(x_hat, P_filter, self.A_hat, self.B_hat, u_previous, y, p.state_filter.Q,
                            p.state_filter.R, gate, self.live, x_new, P_new, K_new, outcome)
        rejected = (outcome == REJECTED) & self.live
        self._to_single((outcome != UPDATED) & (outcome != REJECTED))   # not positive definite, or a reading missing
        self.rejections[:, (k - 1) % REJECTION_WINDOW] = rejected
        change = rejected & (self.rejections.sum(axis=1) >= REJECTIONS_FOR_CHANGE)
        if change.any():
            self._change(k, change)
        self.counts["rejected_measurements"] += rejected
        return np.where(rejected[:, None], np.nan, y), x_new, P_new, K_new

    def _change(self, k: int, change: np.ndarray) -> None:
        """A burst of rejections: the monitor suspends its gate, the loop opens the parameter
        covariance (:meth:`flightid.testbed.monitor.Monitor.after_filter`)."""
        runs = np.flatnonzero(change)
        self.suspended_until[runs] = k + self.parts.monitor.gate_after_k
        self.changed[runs] = True
        self.rejections[runs] = False
        self.nis_count[runs], self.nis_sum[runs] = 0, 0.0
        self.counts["change_detections"] += change
        for r in runs:
            estimate = ParameterEstimate(q=self.q[r].copy(), P=self.P[r].copy(), structure=self.structure)
            self.P[r] = estimate.widened(relative_std=CHANGE_INFLATION, absolute_std=CHANGE_INFLATION_FLOOR).P
            self.events[r].append(Event(k * self.dt, "persistent large innovations: change suspected, gate "
                                                     "suspended, parameter covariance opened"))

    def _identify(self, k: int, y_previous, u_previous, y_used, cross) -> None:
        """One identification of every run, and the divergence watch on its innovations."""
        identifier, R, n, p = self.parts.identifier, self.R, self.n, self.p
        phi = np.concatenate((y_previous, u_previous), axis=1)
        q_new, P_new, nu, nis = np.empty((R, p)), np.empty((R, p, p)), np.full((R, n), np.nan), np.full(R, np.nan)
        status = np.full(R, kernels.SKIPPED, dtype=np.int64)
        if isinstance(identifier, MinimumVariance):
            theta_known, rows, cols, n_states, noise_var, coupling, Q, use_Q, corrects, closed_loop = \
                identifier._kernel_arguments
            kernels.mv_runs(self.q, self.P, phi, y_used, cross if closed_loop else np.zeros((R,) + _NO_CROSS.shape),
                            _NO_T, theta_known, rows, cols, n_states, noise_var, coupling, Q, use_Q, corrects,
                            closed_loop, self.live, q_new, P_new, nu, nis, status)
        else:
            self._least_squares(identifier, phi, y_used, q_new, P_new, nu, nis, status)
        self._to_single(status == kernels.FAILED)
        updated = (status == kernels.UPDATED) & self.live
        self.q = np.where(updated[:, None], q_new, self.q)
        self.P = np.where(updated[:, None, None], P_new, self.P)
        self.innovation = np.where(updated[:, None], nu, self.innovation)
        self.nis = np.where(updated, nis, self.nis)
        self.updates += updated
        self.skipped += (status == kernels.SKIPPED) & self.live
        self.counts["identifications"] += self.live
        self.counts["skipped_samples"] += (status == kernels.SKIPPED) & self.live
        theta = np.empty((R, n, n + self.m))
        kernels.blocks_runs(self.structure.theta_known, self.structure.rows, self.structure.cols, self.q, updated,
                            theta, self.A_hat, self.B_hat)
        watched = updated & np.isfinite(nis)
        if watched.any():
            self._watch_divergence(k, watched, nis)

    def _least_squares(self, identifier: WeightedLeastSquares, phi, y_next, q_new, P_new, nu, nis, status) -> None:
        """The WLS update of the live runs with a finite pair (numpy over the run axis)."""
        good = self.live & np.isfinite(phi).all(axis=1) & np.isfinite(y_next).all(axis=1)
        runs = np.flatnonzero(good)
        if not len(runs):
            return
        C, z = regression_terms(self.structure, phi[runs], y_next[runs])
        P = self.P[runs] if identifier.forgetting == 1.0 else self.P[runs] / identifier.forgetting
        try:
            q, P_plus, innovation, S_inv = regression_step(self.q[runs], P, C, z, identifier.R)
        except EstimatorError:     # a run's S not positive definite: the single loop says which and how
            status[runs] = kernels.FAILED
            return
        q_new[runs], P_new[runs], nu[runs] = q, P_plus, innovation
        nis[runs] = [innovation_diagnostics(v, S)["nis"] for v, S in zip(innovation, S_inv, strict=True)]
        finite = np.isfinite(q).all(axis=1) & np.isfinite(P_plus).all(axis=(1, 2))
        definite = np.empty(len(runs), dtype=bool)
        kernels.positive_definite_runs(np.where(finite[:, None, None], P_plus, np.eye(self.p)), finite, definite)
        status[runs] = np.where(finite & definite, kernels.UPDATED, kernels.FAILED)

    def _watch_divergence(self, k: int, watched: np.ndarray, nis: np.ndarray) -> None:
        """:meth:`flightid.testbed.monitor.Monitor.after_identification` of the watched runs."""
        monitor = self.parts.monitor
        full = watched & (self.nis_count == NIS_WINDOW)
        runs = np.flatnonzero(full)
        self.nis_sum[runs] -= self.recent_nis[runs, self.nis_next[runs]]
        runs = np.flatnonzero(watched)
        self.recent_nis[runs, self.nis_next[runs]] = nis[runs]
        self.nis_next[runs] = (self.nis_next[runs] + 1) % NIS_WINDOW
        self.nis_count[runs] = np.minimum(self.nis_count[runs] + 1, NIS_WINDOW)
        self.nis_sum[runs] += nis[runs]
        mean = self.nis_sum / np.maximum(self.nis_count, 1)
        rearming = np.flatnonzero(watched & self.changed & (self.nis_count >= REARM_WINDOW))
        recent = np.zeros(len(rearming))
        for j in range(REARM_WINDOW, 0, -1):                 # summed oldest first, as sum() of the last ten
            recent += self.recent_nis[rearming, (self.nis_next[rearming] - j) % NIS_WINDOW]
        self.changed[rearming] = recent / REARM_WINDOW > REARM_NIS_FACTOR * monitor.n_states
        warn = watched & (self.nis_count == NIS_WINDOW) & (mean > monitor.divergence_nis) & ~self.divergence_warned
        for r in np.flatnonzero(warn):
            self.counts["divergence_warnings"][r] += 1
            self.events[r].append(Event(k * self.dt, f"estimator innovations {mean[r] / monitor.n_states:.1f} x their "
                                                     "predicted size: divergence suspected"))
        self.divergence_warned |= warn
        self.divergence_warned &= ~(watched & (mean <= monitor.divergence_nis))

    def _adapt_first(self):
        """The gains before the first identification: the start estimate's, the same for every run."""
        start = self.parts.initial_estimate
        gains = self.parts.controller.adapt(A_hat=start.A, B_hat=start.B, previous=None)
        self.counts["adaptations"] += 1
        self.kept = np.zeros(self.R, dtype=bool)
        self.reasons = [None] * self.R
        return tuple(np.repeat(np.asarray(g)[None], self.R, 0).copy()
                     for g in (gains.feedforward_state, gains.feedforward_input, gains.feedback))

    def _adapt(self, gains, time_s: float) -> None:
        """:meth:`flightid.testbed.loop._Run._adapt` of every live run, in place in ``gains``."""
        controller, R = self.parts.controller, self.R
        F_x, F_u, K = gains
        designed = np.zeros(R, dtype=bool)
        new = tuple(np.empty_like(g) for g in gains)
        kernels.design_runs(self.A_hat, self.B_hat, controller.reference.A, controller.reference.B,
                            controller.state_weight, controller.input_weight, controller.condition_limit,
                            DOUBLING_TOLERANCE, DOUBLING_MAX_ITERATIONS, self.live, *new, designed)
        for row, column in controller._signed:                # the sign check comes before the design
            designed &= self.B_hat[:, row, column] * controller.effectiveness_signs[row, column] > 0
        refusing = self.kept.copy()
        for r in np.flatnonzero(self.live & ~designed):        # refused, or a fallback gain: the single run's path
            previous = ControllerGains(feedforward_state=F_x[r], feedforward_input=F_u[r], feedback=K[r],
                                       A_p=self.A_hat[r], B_p=self.B_hat[r], kept_previous=bool(self.kept[r]),
                                       reason=self.reasons[r])
            chosen = controller.adapt(A_hat=self.A_hat[r], B_hat=self.B_hat[r], previous=previous)
            F_x[r], F_u[r], K[r] = chosen.feedforward_state, chosen.feedforward_input, chosen.feedback
            self.kept[r], self.reasons[r] = chosen.kept_previous, chosen.reason
        for old, designed_gain in zip(gains, new, strict=True):
            old[designed] = designed_gain[designed]
        self.kept &= ~designed
        self.counts["adaptations"] += self.live
        self.counts["kept_previous_gains"] += self.kept & self.live
        for r in np.flatnonzero(self.live & (self.kept != refusing)):
            self.events[r].append(Event(time_s, f"adaptation keeps the previous gains: {self.reasons[r]}"
                                        if self.kept[r] else "adaptation resumed"))

    # ------------------------------------------------------------------ results
    def result(self, r: int) -> RunResult:
        """Run r's result, as :meth:`flightid.testbed.loop.ClosedLoop.run` gives it."""
        p, scenario = self.parts, self.scenarios[r]
        diagnostics = ({"innovation": self.innovation[r].copy(), "nis": float(self.nis[r])}
                       if self.updates[r] else {})
        final = ParameterEstimate(q=self.q[r].copy(), P=self.P[r].copy(), structure=self.structure,
                                  updates=int(self.updates[r]), skipped=int(self.skipped[r]), diagnostics=diagnostics)
        counts = Counts(**{name: int(count[r]) for name, count in self.counts.items()})
        return RunResult(
            scenario=scenario, truth=self.truth, structure=self.structure, true_parameters=p.true_parameters,
            columns=self.columns, history=self.history[r], counts=counts,
            estimator_options={"method": scenario.estimator.method, **p.identifier.options}, completed=True,
            end_reason="completed", final_estimate=final, events=self.events[r], wall_time_s=self.wall_time_s)
