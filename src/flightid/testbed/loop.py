"""The closed loop: identify on-line, adapt the model-following controller, fly.

One step every T (paper section 8.2, DESIGN "data flow")::

    y(k) = x(k) + eta(k)                         measurement (eq. 2)
    xh(k) = state filter on (Ah, Bh)             eq. 24
    every ell samples: identifier.update         eqs. 9, 14, 15 (21, 25-28)
    every adaptation period: controller.adapt    Alag-Kaufman gains from (Ah, Bh)
    u(k) = u1 + u2 = F_x x_m + F_u u_m + K (x_m - xh)
    x(k+1) = plant.step(u(k)),  x_m(k+1) = A_m x_m + B_m u_m
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
import scipy.special

from flightid.aircraft.truth_model import TruthModel, build_truth_model
from flightid.compiled import is_positive_definite
from flightid.control import HandlingQualities, ModelFollowingController, ReferenceModel
from flightid.errors import EstimatorError, FlightIdError
from flightid.identification import ParameterStructure, StateFilter, make_estimator
from flightid.testbed.faults import FaultInjector
from flightid.testbed.pilot import pilot_inputs
from flightid.testbed.plants import JSBSimPlant, LinearPlant, Plant
from flightid.testbed.scenario import Scenario

#: Estimator faults (a failed factorisation, a lost covariance) survived by a reset before the run ends.
MAX_ESTIMATOR_RESETS = 10
#: On a detected change, each parameter's standard deviation grows by this fraction of its value.
CHANGE_INFLATION = 0.2
#: Identifications over which the mean normalised innovation squared is watched for divergence.
NIS_WINDOW = 25
#: Roll-rate tracking is scored after this time (the paper: "reasonable after 15 s").
TRACKING_START_S = 15.0


class Observer(Protocol):
    """What the loop tells a recorder or a telemetry link (every method optional in practice)."""

    def on_sample(self, loop: "ClosedLoop", k: int) -> None: ...
    def on_identification(self, loop: "ClosedLoop", k: int) -> None: ...
    def on_event(self, loop: "ClosedLoop", k: int, text: str) -> None: ...


@dataclass
class RunResult:
    """What one run produced: histories (time, signal) with their column names, and counts.

    ``history`` has one row per sample, columns named in ``columns``.
    """

    scenario: Scenario
    truth: TruthModel
    parameter_names: tuple[str, ...]
    true_parameters: np.ndarray
    columns: list[str]
    history: np.ndarray
    counts: dict
    estimator_options: dict
    completed: bool
    end_reason: str
    events: list[tuple[float, str]] = field(default_factory=list)
    wall_time_s: float = 0.0

    def column(self, name: str) -> np.ndarray:
        return self.history[:, self.columns.index(name)]

    @property
    def final_parameters(self) -> np.ndarray:
        return self.history[-1, [self.columns.index(n) for n in self.parameter_names]]

    def summary(self) -> dict:
        """The run's figures: the keys of ``summary.json``."""
        final, true = self.final_parameters, self.true_parameters
        time_s = self.column("time_s")
        after = time_s >= TRACKING_START_S
        model = self.column("model_p")
        error_rms = _rms((self.column("true_p") - model)[after])
        model_rms = _rms(model[after])
        saturated = self.history[:, [self.columns.index("saturated_aileron"), self.columns.index("saturated_rudder")]]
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
            "tracking": {
                "roll_rate_rms_error_after_15s": error_rms,
                "roll_rate_model_rms": model_rms,
                "roll_rate_relative_rms_error_after_15s": error_rms / model_rms if model_rms else None,
            },
            "saturation_fraction": float(np.mean(saturated.any(axis=1))) if len(saturated) else 0.0,
            "counts": self.counts,
            "events": [{"time_s": t, "text": text} for t, text in self.events],
            "wall_time_s": self.wall_time_s,
        }


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if len(values) else None


def make_plant(scenario: Scenario, truth: TruthModel) -> Plant:
    if scenario.flight.plant == "linear":
        return LinearPlant(truth=truth)
    faults = scenario.faults
    return JSBSimPlant(truth=truth, turbulence_severity=faults.turbulence_severity,
                       turbulence_wind_20ft_m_s=faults.turbulence_wind_20ft_m_s, seed=scenario.flight.seed)


def truth_for(scenario: Scenario) -> TruthModel:
    flight = scenario.flight
    return build_truth_model(condition=flight.condition, aircraft=flight.aircraft, airframe=flight.airframe,
                             dt=scenario.timing.dt_s)


class ClosedLoop:
    """One run of a scenario, stepped sample by sample; observers see every sample.

    The current values (``x``, ``y``, ``estimate``, ``state_estimate``, ``gains``, ``command``,
    ``x_model``, ``u_model``) are public so recorders and telemetry can read them.
    """

    def __init__(self, scenario: Scenario, *, truth: TruthModel | None = None, plant: Plant | None = None,
                 noise: np.ndarray | None = None) -> None:
        self.scenario = scenario
        self.truth = truth if truth is not None else truth_for(scenario)
        self.plant = plant if plant is not None else make_plant(scenario, self.truth)
        timing = scenario.timing
        self.dt = timing.dt_s
        self.n_samples = int(round(scenario.flight.duration_s / self.dt))
        self.noise = noise if noise is not None else measurement_noise(scenario, n_states=self.truth.A.shape[0])
        # The filters need a positive noise level even for a noise-free run.
        noise_std = np.maximum(np.asarray(scenario.noise.std_si), 1e-9)

        self.structure = ParameterStructure.fc2(self.truth.theta, state_names=self.truth.state_names,
                                                input_names=self.truth.input_names)
        self.true_parameters = self.structure.unknowns(self.truth.theta)
        options = dict(scenario.estimator.options)
        self.identifier = make_estimator(scenario.estimator.method, structure=self.structure,
                                         noise_std=noise_std, **_with_ell(scenario, options))
        theta0 = self.structure.theta_from(self.true_parameters * scenario.estimator.initial_fraction)
        self.estimate = self.identifier.initial(theta0=theta0)
        # The state filter's process noise: the model error of 50 % wrong parameters is large
        # early on; a modest process noise keeps the filter following the measurements.
        self.state_filter = StateFilter(noise_std=noise_std, process_noise_std=0.5 * noise_std)

        targets = scenario.reference_model
        self.reference = ReferenceModel.from_plant(
            A_continuous=self.truth.A_continuous, B_continuous=self.truth.B_continuous, dt=self.dt,
            feedback=targets.design,
            handling_qualities=HandlingQualities(roll_time_constant_s=targets.roll_time_constant_s,
                                                 dutch_roll_damping=targets.dutch_roll_damping,
                                                 spiral_time_constant_s=targets.spiral_time_constant_s))
        self.controller = ModelFollowingController(reference=self.reference)
        pilot = scenario.pilot
        self.pilot = pilot_inputs(times_s=np.arange(self.n_samples + 1) * self.dt,
                                  aileron_amplitude_rad=np.radians(pilot.aileron_amplitude_deg),
                                  rudder_amplitude_rad=np.radians(pilot.rudder_amplitude_deg),
                                  frequency_hz=pilot.frequency_hz)
        self.columns = (
            ["time_s"]
            + [f"true_{s}" for s in self.truth.state_names]
            + [f"measured_{s}" for s in self.truth.state_names]
            + [f"estimated_{s}" for s in self.truth.state_names]
            + [f"model_{s}" for s in self.truth.state_names]
            + [f"pilot_{i}" for i in self.truth.input_names]
            + [f"control_{i}" for i in self.truth.input_names]
            + [f"saturated_{i}" for i in self.truth.input_names]
            + list(self.structure.names)
        )
        self.counts = {"samples": 0, "identifications": 0, "adaptations": 0, "kept_previous_gains": 0,
                       "saturated_samples": 0, "skipped_samples": 0, "missing_measurements": 0,
                       "rejected_measurements": 0, "estimator_resets": 0, "divergence_warnings": 0,
                       "change_detections": 0}
        self.events: list[tuple[float, str]] = []
        self.faults = FaultInjector(scenario.faults, n_samples=self.n_samples, dt=self.dt,
                                    noise_std=np.asarray(scenario.noise.std_si), seed=scenario.flight.seed)
        monitor = scenario.monitor
        # Chi-square threshold of the normalised innovation squared (n degrees of freedom).
        self.n_states = n_states = self.truth.A.shape[0]
        self.gate = scipy.special.chdtri(n_states, monitor.gate_probability) if monitor.gate_probability > 0 else None
        self.gate_after_k = int(round(monitor.gate_after_s / self.dt))
        self.divergence_nis = monitor.divergence_nis_factor * n_states

    def run(self, *, observers: tuple = (), progress: Callable[[int, int], None] | None = None) -> RunResult:
        started = time.perf_counter()
        scenario, dt, n = self.scenario, self.dt, self.n_samples
        self.observers = observers
        history = np.full((n + 1, len(self.columns)), np.nan)
        on_substep = _substep_dispatch(observers, self)
        self.x = self.plant.lateral_state()
        self.x_model = np.zeros(self.n_states)
        self.y = self.faults.measure(self.x + self.noise[0], 0)
        self.state_estimate = self.state_filter.initial(x0=np.where(np.isfinite(self.y), self.y, 0.0))
        onsets = sorted(self.faults.faults.events())     # told to observers when they happen
        self._recent_rejections: collections.deque[bool] = collections.deque(maxlen=10)
        self._gate_suspended_until = 0
        self._recent_nis: collections.deque[float] = collections.deque(maxlen=NIS_WINDOW)
        self._divergence_warned = False
        self.gains = self.controller.adapt(A_hat=self.estimate.A, B_hat=self.estimate.B, previous=None)
        self.counts["adaptations"] += 1
        y_previous = u_previous = y_used = None
        identify_every, adapt_every = self.identifier.ell, scenario.timing.adaptation_every
        end_reason, completed, k = "completed", True, 0
        try:
            for k in range(n + 1):
                self.time_s = k * dt
                while onsets and onsets[0][0] <= self.time_s + 1e-9:
                    self._event(k, onsets.pop(0)[1])
                if k > 0:
                    y_used = self._measure_and_filter(k, u_previous)
                    if k % identify_every == 0:
                        self._identify(k, y_previous, u_previous, y_used)
                    if k % adapt_every == 0:
                        self._adapt(k)
                self.u_model = self.pilot[k]
                # The loop's own arrays, right by construction: no argument checks on every sample.
                self.command = self.controller.command(self.gains, x_plant=self.state_estimate.x,
                                                       x_model=self.x_model, u_model=self.u_model,
                                                       check_inputs=False)
                if self.command.saturated.any():
                    self.counts["saturated_samples"] += 1
                self.row = np.concatenate([
                    [self.time_s], self.x, self.y, self.state_estimate.x, self.x_model, self.u_model,
                    self.command.u, self.command.saturated, self.estimate.q], out=history[k])
                self.counts["samples"] += 1
                for observer in observers:
                    observer.on_sample(self, k)
                if progress is not None:
                    progress(k, n)
                if k == n:
                    break
                applied, u_previous = self.faults.actuate(self.command.u, k)
                y_previous = y_used if k > 0 else self.y
                self.x = self.plant.step(surfaces_rad=applied, on_substep=on_substep)
                self.x_model = self.reference.step(self.x_model, self.u_model, check_inputs=False)
                if self.plant.end_reason:
                    end_reason, completed = self.plant.end_reason, False
                    self._event(k, f"run ended: {end_reason}")
                    break
        except KeyboardInterrupt:
            end_reason, completed = f"interrupted by the user at t = {k * dt:.1f} s", False
        except FlightIdError as error:
            end_reason, completed = f"{type(error).__name__} at t = {k * dt:.1f} s: {error}", False
            self._event(k, end_reason)
        rows = history[: self.counts["samples"]]
        return RunResult(
            scenario=scenario, truth=self.truth, parameter_names=self.structure.names,
            true_parameters=self.true_parameters, columns=self.columns, history=rows, counts=dict(self.counts),
            estimator_options={"method": scenario.estimator.method, **self.identifier.options},
            completed=completed, end_reason=end_reason, events=list(self.events),
            wall_time_s=time.perf_counter() - started,
        )

    def _measure_and_filter(self, k: int, u_previous: np.ndarray) -> np.ndarray:
        """Measure, run the gated state filter (24), watch for a change; the y the identifier may use."""
        self.y = self.faults.measure(self.x + self.noise[k], k)
        before = self.state_estimate
        gate = self.gate if k >= max(self.gate_after_k, self._gate_suspended_until) else None
        self.state_estimate = self.state_filter.update(before, A=self.estimate.A, B=self.estimate.B,
                                                       u_previous=u_previous, y=self.y, gate=gate,
                                                       check_inputs=False)
        was_rejected = self.state_estimate.rejected > before.rejected
        self._recent_rejections.append(was_rejected)
        if was_rejected and sum(self._recent_rejections) >= 3:
            # Spikes are isolated; innovations that stay large mean the aircraft changed, which the
            # identifier must learn: stop gating for a while and open up the parameter covariance.
            self.counts["change_detections"] += 1
            self._gate_suspended_until = k + self.gate_after_k
            self._recent_rejections.clear()
            q = np.asarray(self.estimate.q)
            self.estimate = dataclasses.replace(
                self.estimate, P=self.estimate.P + np.diag((CHANGE_INFLATION * np.abs(q) + 1e-3) ** 2))
            self._event(k, "persistent large innovations: change suspected, gate suspended, "
                        "parameter covariance opened")
        if self.state_estimate.skipped > before.skipped:            # a NaN or Inf in y(k)
            self.counts["missing_measurements"] += 1
        if was_rejected:
            # A gated-out sample is as good as missing for the identifier too.
            self.counts["rejected_measurements"] += 1
            return np.full_like(self.y, np.nan)
        return self.y

    def _identify(self, k: int, y_previous, u_previous, y_used) -> None:
        """One identification, with the estimator-fault reset and the divergence monitor."""
        skipped, good = self.estimate.skipped, self.estimate
        try:
            self.estimate = self.identifier.update(self.estimate, y=y_previous, u=u_previous, y_next=y_used)
            # (update raises on non-finite values itself.)
            fault = None if is_positive_definite(self.estimate.P) else "covariance not positive definite"
        except EstimatorError as error:
            fault = str(error).split(":")[0]
        self.counts["identifications"] += 1
        self.counts["skipped_samples"] += self.estimate.skipped - skipped
        if fault:
            self.counts["estimator_resets"] += 1
            if self.counts["estimator_resets"] > MAX_ESTIMATOR_RESETS:
                raise EstimatorError(f"more than {MAX_ESTIMATOR_RESETS} estimator faults, the last: {fault}")
            self.estimate = dataclasses.replace(good, P=good.P * 10.0)
            self._event(k, f"estimator fault ({fault}): reset to the last good estimate")
        nis = self.estimate.diagnostics.get("nis") if self.estimate.updates > good.updates else None
        if nis is not None and math.isfinite(nis):
            self._recent_nis.append(nis)
            mean_nis = sum(self._recent_nis) / len(self._recent_nis)
            if len(self._recent_nis) == NIS_WINDOW and mean_nis > self.divergence_nis and not self._divergence_warned:
                self._divergence_warned = True
                self.counts["divergence_warnings"] += 1
                self._event(k, f"estimator innovations {mean_nis / self.n_states:.1f} x their predicted size: "
                            "divergence suspected")
            elif mean_nis <= self.divergence_nis:
                self._divergence_warned = False
        for observer in self.observers:
            observer.on_identification(self, k)

    def _adapt(self, k: int) -> None:
        self.gains = self.controller.adapt(A_hat=self.estimate.A, B_hat=self.estimate.B, previous=self.gains)
        self.counts["adaptations"] += 1
        if self.gains.kept_previous:
            self.counts["kept_previous_gains"] += 1
            self._event(k, f"adaptation kept the previous gains: {self.gains.reason}")

    def _event(self, k: int, text: str) -> None:
        self.events.append((k * self.dt, text))
        for observer in self.observers:
            observer.on_event(self, k, text)


def measurement_noise(scenario: Scenario, *, n_states: int) -> np.ndarray:
    """The run's measurement noise eta(k) (eq. 2), (samples + 1, n_states), drawn from the scenario's seed.

    Drawn whole before the run, so runs that differ only in the estimator see the same draw.
    """
    n_samples = int(round(scenario.flight.duration_s / scenario.timing.dt_s))
    rng = np.random.default_rng(scenario.flight.seed)
    return rng.standard_normal((n_samples + 1, n_states)) * np.asarray(scenario.noise.std_si)


def _with_ell(scenario: Scenario, options: dict) -> dict:
    """The scenario's identification period for every method but the EKF, which filters every sample."""
    if "ell" not in options and scenario.estimator.method != "ekf":
        options["ell"] = scenario.timing.identification_every
    return options


def _substep_dispatch(observers, loop):
    listeners = [o.on_substep for o in observers if hasattr(o, "on_substep")]
    if not listeners:
        return None

    def dispatch(state):
        for listener in listeners:
            listener(loop, state)

    return dispatch


def run_scenario(scenario: Scenario, *, truth: TruthModel | None = None, observers: tuple = (),
                 progress: Callable[[int, int], None] | None = None, noise: np.ndarray | None = None) -> RunResult:
    """Fly ``scenario`` once and return its :class:`RunResult` (the library entry point of ``flightid fly``)."""
    return ClosedLoop(scenario, truth=truth, noise=noise).run(observers=observers, progress=progress)
