"""Monte Carlo evidence for the identifiers (paper sections 6 and 8; docs/method.md sections 4 and 6).

Open loop on the linear truth model (FC2 by default): one input history (the paper's aileron square wave,
5 deg at 0.4 Hz, plus a rudder square wave so every parameter is excited), many measurement-noise
seeds, every estimate starting at 50 % of truth, at several noise levels. For each method it
reports bias, scatter and RMS error at fixed horizons beside the equation-error Cramér–Rao bound
of the pairs it used (:mod:`flightid.identification.information`), the scatter against the filter's own
predicted standard deviation, the paper's "most accurate on how many parameters" count, and the
mean-square error against the number of updates with its log-log slope (Theorem 1: -1).

The bare F-16's spiral diverges slowly (doubling in about 48 s); over 300 s it would take the
bank to tens of radians. The aileron therefore carries a weak bank hold on the *true* state,
``-0.2 phi`` (a known input, independent of the measurement noise), which keeps the bank within
a few tens of degrees and leaves the regression's noise structure as the paper has it.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.errors import InputError
from flightid.evidence.parallel import process_pool
from flightid.evidence.study_plots import plot_bias_reduction, plot_mse_against_updates, plot_rmse_against_noise
from flightid.evidence.variants import OPEN_LOOP_ESTIMATORS, OPEN_LOOP_REFUSED, open_loop_options
from flightid.files import write_text_atomic
from flightid.identification.information import bound_std, equation_error_information
from flightid.identification.registry import make_estimator, resolve_method
from flightid.identification.structure import ParameterStructure
from flightid.testbed import interruption
from flightid.testbed.pilot import square_wave
from flightid.testbed.scenario import DEFAULT_NOISE_STD_DEG

#: The paper's insensitive parameters and others its text singles out (section 8.2).
INSENSITIVE = ("a13", "b11", "a33", "b12")
#: Aileron bank hold on the true state (rad per rad of bank), see the module docstring.
BANK_HOLD = 0.2


@dataclass(frozen=True)
class StudyConfig:
    """What one study runs (written beside its results as ``study.json``)."""

    runs: int = 200
    duration_s: float = 300.0
    horizons_s: tuple[float, ...] = (20.0, 60.0, 300.0)
    noise_scales: tuple[float, ...] = (0.5, 1.0, 2.0)
    noise_std_deg: tuple[float, ...] = DEFAULT_NOISE_STD_DEG
    variants: tuple[str, ...] = OPEN_LOOP_ESTIMATORS
    aileron_amplitude_deg: float = 5.0
    rudder_amplitude_deg: float = 2.0
    frequency_hz: float = 0.4
    initial_fraction: float = 0.5
    first_seed: int = 0
    workers: int = 2

    def check(self) -> None:
        if self.runs < 2:
            raise InputError(f"study: runs = {self.runs}; expected at least 2 (scatter needs two)")
        if not self.duration_s > 0:
            raise InputError(f"study: duration_s = {self.duration_s}; expected > 0")
        if not math.isfinite(self.initial_fraction):
            raise InputError(f"study: initial_fraction = {self.initial_fraction}; expected a finite number")
        bad = [h for h in self.horizons_s if not 0 < h <= self.duration_s]
        if bad:
            raise InputError(f"study: horizons {bad} s; expected within (0, {self.duration_s}] s")
        refused = [v for v in self.variants if v in OPEN_LOOP_REFUSED]
        if refused:
            raise InputError(f"study: {refused} are not open-loop variants (mv_paper differs from mv only in a "
                             "closed loop; mv_prior's R_omega can lose definiteness with the open loop's "
                             "correlated known rows); expected other methods, e.g. "
                             f"{', '.join(OPEN_LOOP_ESTIMATORS)}")
        for variant in self.variants:
            try:
                resolve_method(variant)
            except InputError as error:
                raise InputError(f"study: {error}") from None
        if any(not s > 0 for s in self.noise_scales):
            raise InputError(f"study: noise scales {list(self.noise_scales)}; expected numbers > 0")


def open_loop_flight(truth: TruthModel, config: StudyConfig) -> tuple[np.ndarray, np.ndarray]:
    """The true states (N+1, 4) and inputs (N, 2) every seed of the study shares."""
    n_samples = int(round(config.duration_s / truth.dt))
    x = np.zeros((n_samples + 1, truth.A.shape[0]))
    u = np.zeros((n_samples, truth.B.shape[1]))
    for k in range(n_samples):
        t = k * truth.dt
        u[k, 0] = square_wave(t, amplitude=np.radians(config.aileron_amplitude_deg), frequency_hz=config.frequency_hz)
        u[k, 0] -= BANK_HOLD * x[k, 3]
        u[k, 1] = square_wave(t, amplitude=np.radians(config.rudder_amplitude_deg),
                              frequency_hz=config.frequency_hz / 2)
        x[k + 1] = truth.A @ x[k] + truth.B @ u[k]
    return x, u


@dataclass
class _Job:
    theta: np.ndarray
    x: np.ndarray
    u: np.ndarray
    dt: float
    noise_std: np.ndarray
    seed: int
    variants: tuple[str, ...]
    horizons_s: tuple[float, ...]
    initial_fraction: float


def _run_seed(job: _Job) -> dict:
    """Every variant on one noise draw: estimates and predicted std at the horizons, and the
    normalised squared error after every update."""
    structure = ParameterStructure.fc2(job.theta)
    q_true = structure.unknowns(job.theta)
    rng = np.random.default_rng(job.seed)
    y = job.x + rng.standard_normal(job.x.shape) * job.noise_std
    theta0 = structure.theta_from(q_true * job.initial_fraction)
    horizon_samples = [int(round(h / job.dt)) for h in job.horizons_s]
    out = {}
    for label in job.variants:
        estimator = make_estimator(label, structure=structure, noise_std=job.noise_std, start_theta=job.theta,
                                   **open_loop_options(resolve_method(label).base))
        estimate = estimator.initial(theta0=theta0)
        ell = estimator.ell
        at_horizon = {}
        squared_error = []
        for k in range(0, len(job.u), ell):
            estimate = estimator.update(estimate, y=y[k], u=job.u[k], y_next=y[k + 1])
            squared_error.append(float(np.sum(((estimate.q - q_true) / q_true) ** 2)))
            for h in horizon_samples:
                if k + ell >= h and h not in at_horizon:
                    at_horizon[h] = (np.array(estimate.q), np.sqrt(np.diag(estimate.P)))
        out[label] = {
            "q": np.array([at_horizon[h][0] for h in horizon_samples]),
            "predicted_std": np.array([at_horizon[h][1] for h in horizon_samples]),
            "squared_error": np.array(squared_error),
            "ell": ell,
        }
    return out


@dataclass
class StudyResult:
    """Estimates of every run: ``q[scale][variant]`` is (runs, horizons, p)."""

    config: StudyConfig
    names: tuple[str, ...]
    true: np.ndarray
    q: dict = field(default_factory=dict)
    predicted_std: dict = field(default_factory=dict)
    squared_error: dict = field(default_factory=dict)
    ell: dict = field(default_factory=dict)
    #: ``bound[scale][ell]`` (horizons, p): the equation-error bound of every ell-th pair of the
    #: (shared) true trajectory up to each horizon, with the known noise
    bound: dict = field(default_factory=dict)
    #: which truth model the study flew: aircraft, airframe, condition
    model: str = "the f16 bare airframe at FC2 (Mach 0.9, 3000 m)"

    def statistics(self, scale: float, variant: str) -> dict:
        """bias, std, RMS error, predicted std (mean over runs) and the scatter ratio: (horizons, p) each."""
        q = self.q[scale][variant]
        error = q - self.true
        std = q.std(axis=0, ddof=1)
        predicted = self.predicted_std[scale][variant].mean(axis=0)
        return {
            "bias": error.mean(axis=0),
            "std": std,
            "rmse": np.sqrt(np.mean(error**2, axis=0)),
            "predicted_std": predicted,
            "scatter_ratio": std / predicted,
            "bias_in_standard_errors": error.mean(axis=0) / (std / np.sqrt(len(q))),
        }

    def mse_slope(self, scale: float, variant: str) -> float:
        """Log-log slope of the mean normalised squared error against the update count, fitted
        over the second half of the updates (Theorem 1 predicts -1)."""
        mse = self.squared_error[scale][variant].mean(axis=0)
        k = np.arange(1, len(mse) + 1)
        half = slice(len(mse) // 2, None)
        return float(np.polyfit(np.log(k[half]), np.log(mse[half]), 1)[0])


def pair_bounds(structure: ParameterStructure, x: np.ndarray, u: np.ndarray, *, A: np.ndarray, noise_std,
                ell: int, horizons: list[int]) -> np.ndarray:
    """The bound (horizons, p) of the pairs (x(k), u(k)) -> x(k+1), k = 0, ell, 2 ell, ... that an
    identifier with period ``ell`` has absorbed by each horizon (in samples)."""
    starts = np.arange(0, len(u), ell)
    information = equation_error_information(structure, np.hstack([x[starts], u[starts]]), starts,
                                             noise_var=np.asarray(noise_std) ** 2, A=A)
    return np.array([bound_std(information[np.searchsorted(starts, h) - 1]) for h in horizons])


def run_study(truth: TruthModel, config: StudyConfig, *, progress=None) -> StudyResult | None:
    """Run the Monte Carlo study (seeds in a process pool of ``config.workers``); None when a Ctrl-C
    or SIGTERM stopped it (a partial Monte Carlo is no evidence). ``progress(done, total)`` per run."""
    config.check()
    structure = ParameterStructure.fc2(truth.theta)
    x, u = open_loop_flight(truth, config)
    result = StudyResult(config=config, names=structure.names, true=structure.unknowns(truth.theta),
                         model=f"the {truth.aircraft} {truth.airframe} airframe at {truth.condition.label}")
    for scale in config.noise_scales:
        noise_std = np.radians(np.asarray(config.noise_std_deg)) * scale
        jobs = [_Job(truth.theta, x, u, truth.dt, noise_std, config.first_seed + i, config.variants,
                     config.horizons_s, config.initial_fraction) for i in range(config.runs)]
        with process_pool(max(config.workers, 1)) as pool:
            mapped = (pool.map(_run_seed, jobs, chunksize=max(1, len(jobs) // (4 * config.workers)))
                      if config.workers > 1 else map(_run_seed, jobs))
            runs = []
            for run in mapped:
                runs.append(run)
                if progress:
                    progress(len(runs) + config.runs * config.noise_scales.index(scale),
                             config.runs * len(config.noise_scales))
                if interruption.requested():
                    pool.shutdown(cancel_futures=True)
                    return None
        result.q[scale], result.predicted_std[scale], result.squared_error[scale] = {}, {}, {}
        for variant in config.variants:
            result.q[scale][variant] = np.array([r[variant]["q"] for r in runs])
            result.predicted_std[scale][variant] = np.array([r[variant]["predicted_std"] for r in runs])
            result.squared_error[scale][variant] = np.array([r[variant]["squared_error"] for r in runs])
            result.ell[variant] = runs[0][variant]["ell"]
        horizons = [int(round(h / truth.dt)) for h in config.horizons_s]
        result.bound[scale] = {ell: pair_bounds(structure, x, u, A=truth.A, noise_std=noise_std, ell=ell,
                                                horizons=horizons) for ell in sorted(set(result.ell.values()))}
    return result


def study_report(result: StudyResult) -> str:
    """The markdown report: accuracy tables per noise level and horizon, the paper's count,
    bias in standard errors, scatter against predicted std, the MSE slopes."""
    config = result.config
    variants = list(config.variants)
    lines = [
        f"# Identifier study: open loop on the linear truth model of {result.model}",
        "",
        f"{config.runs} noise seeds per level, {config.duration_s:g} s, estimates from "
        f"{100 * config.initial_fraction:g} % of truth; inputs: aileron square wave "
        f"{config.aileron_amplitude_deg:g} deg at {config.frequency_hz:g} Hz (with a bank hold "
        f"{BANK_HOLD:g} phi on the true state), rudder square wave {config.rudder_amplitude_deg:g} deg "
        f"at {config.frequency_hz / 2:g} Hz. Noise (scale 1): "
        f"{', '.join(f'{s:g}' for s in config.noise_std_deg)} (p, r deg/s; beta, phi deg). "
        "Identification period ell: " + ", ".join(f"{v} {result.ell[v]}" for v in variants) + ".",
        "",
        "mv: minimum variance with bias reduction (eq. 21, exact R_omega, conditional second "
        "moment); mv_nobr: the same without bias reduction.",
    ]
    for scale in config.noise_scales:
        stats = {v: result.statistics(scale, v) for v in variants}
        ells = sorted(result.bound[scale])
        for h_index, horizon in enumerate(config.horizons_s):
            rmse = np.array([stats[v]["rmse"][h_index] for v in variants]) / np.abs(result.true)
            bounds = [result.bound[scale][ell][h_index] / np.abs(result.true) for ell in ells]
            best = np.argmin(rmse, axis=0)
            lines += ["", f"## Noise x{scale:g}, at {horizon:g} s: RMS error, % of |true value|, beside the bound "
                      "of every ell-th pair", "",
                      "| parameter | true | " + " | ".join(f"bound, ell = {ell}" for ell in ells) + " | "
                      + " | ".join(variants) + " |",
                      "|---|---:|" + "---:|" * (len(ells) + len(variants))]
            for j, name in enumerate(result.names):
                cells = [f"**{100 * rmse[i, j]:.1f}**" if best[j] == i else f"{100 * rmse[i, j]:.1f}"
                         for i in range(len(variants))]
                lines.append(f"| {name} | {result.true[j]:.4f} | " + " | ".join(f"{100 * b[j]:.1f}" for b in bounds)
                             + " | " + " | ".join(cells) + " |")
            wins = [int(np.sum(best == i)) for i in range(len(variants))]
            lines.append("| **most accurate on** | | " + "| " * len(ells) + " | ".join(f"**{w}**" for w in wins)
                         + " |")
        last = len(config.horizons_s) - 1
        lines += ["", f"## Noise x{scale:g}, at {config.horizons_s[-1]:g} s: bias in standard errors "
                  f"(mean error / (scatter / sqrt({config.runs}))); |value| > 3 is a bias the runs resolve", "",
                  "| parameter | " + " | ".join(variants) + " |", "|---|" + "---:|" * len(variants)]
        for j, name in enumerate(result.names):
            lines.append(f"| {name} | " + " | ".join(f"{stats[v]['bias_in_standard_errors'][last, j]:+.1f}"
                                                     for v in variants) + " |")
        lines += ["", f"## Noise x{scale:g}, at {config.horizons_s[-1]:g} s: observed scatter / filter's "
                  "predicted standard deviation (1 = the filter knows its accuracy)", "",
                  "| parameter | " + " | ".join(variants) + " |", "|---|" + "---:|" * len(variants)]
        for j, name in enumerate(result.names):
            lines.append(f"| {name} | " + " | ".join(f"{stats[v]['scatter_ratio'][last, j]:.2f}" for v in variants)
                         + " |")
        lines += ["", f"Log-log slope of the mean normalised squared error against updates (second half; "
                  f"Theorem 1 predicts -1), noise x{scale:g}: "
                  + ", ".join(f"{v} {result.mse_slope(scale, v):+.2f}" for v in variants)]
    return "\n".join(lines) + "\n"


def write_study(result: StudyResult, out: Path) -> list[Path]:
    """``study.md``, ``statistics.csv`` (long format), ``study.json`` (the config) and plots."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = result.config
    rows = ["noise_scale,horizon_s,method,parameter,true,bias,std,rmse,predicted_std,scatter_ratio,"
            "bias_in_standard_errors,bound_std"]
    for scale in config.noise_scales:
        for variant in config.variants:
            stats = {**result.statistics(scale, variant), "bound_std": result.bound[scale][result.ell[variant]]}
            for h, horizon in enumerate(config.horizons_s):
                for j, name in enumerate(result.names):
                    rows.append(",".join(str(v) for v in [scale, horizon, variant, name, result.true[j]]
                                         + [f"{stats[key][h, j]:.6g}" for key in
                                            ("bias", "std", "rmse", "predicted_std", "scatter_ratio",
                                             "bias_in_standard_errors", "bound_std")]))
    return [
        write_text_atomic(out / "study.md", study_report(result)),
        write_text_atomic(out / "statistics.csv", "\n".join(rows) + "\n"),
        write_text_atomic(out / "study.json", json.dumps(asdict(config), indent=2) + "\n"),
        plot_mse_against_updates(result, path=out / "mse_vs_updates.png"),
        plot_bias_reduction(result, names=INSENSITIVE, path=out / "bias_reduction.png"),
        plot_rmse_against_noise(result, path=out / "rmse_vs_noise.png"),
    ]


__all__ = ["INSENSITIVE", "StudyConfig", "StudyResult", "open_loop_flight",
           "run_study", "study_report", "write_study"]
