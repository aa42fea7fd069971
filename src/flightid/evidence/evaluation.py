"""How well a run identified: against the trim model, the reachable model and the bound (docs/method.md section 11).

Tracking alone hides identification failure (an adaptive loop follows its model with wrong
parameters), so every run is also scored by its parameters:

- ``reachable``: the noise-free least-squares fit of the flown trajectory (true states, applied
  deflections, the identifier's own pairs), at each checkpoint and at the end;
- ``bound_std``: the equation-error Cramér–Rao bound of those pairs with the known noise levels
  (at each checkpoint), and ``filter_error_bound_std``, the output-error form the EKF can beat the
  equation-error one toward (at the end);
- the **scale-aware error** ``scaled_error``: a parameter's error times the RMS of its regressor,
  over the RMS of its row's state change x_i(k+1) - x_i(k): how much of a step of that state the
  error mispredicts. It is not dominated by parameters whose value is near zero (a31 = 0.0018),
  as relative errors are; the headline figures use it, and relative errors on the eight
  sensitive parameters;
- each input's **own motion**: the share of its variance over the pairs that the true state does
  not explain (``input_independent_share``), the part of that the commanded signals explain
  (``input_commanded_share``: the reference model's state, the pilot's input and the excitation),
  and the part the state filter's error explains beyond them (``input_fed_back_share``: the
  measurement noise fed back through the filter and the gains). Feedback makes an input a
  function of the state; only its own motion separates its column of B from the feedback. What
  none of the three explains is mostly the gains changing as they adapt (docs/closed_loop_bias.md
  section 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightid.identification.information import (
    bound_std,
    equation_error_information,
    filter_error_information,
    reachable_fit,
)
from flightid.identification.kalman import DEFAULT_STATE_PROCESS_FRACTION
from flightid.identification.structure import ParameterStructure
from flightid.testbed.sensitivity import sensitive_parameters

#: Times (s) at which estimates, the reachable model and the bound are kept.
CHECKPOINTS_S = (20.0, 60.0, 120.0, 300.0)
#: The accuracy asked of a parameter: "within" when its relative error against the reachable model
#: is below this, "identifiable" when its bound is.
WITHIN = 0.1
#: The parts of a surface's own motion in :meth:`Evaluation.row`: its own share, the commanded part
#: and the noise fed back (keys ``aileron_own_share``, ...).
OWN_MOTION_PARTS = ("own", "commanded", "fed_back")


def own_motion_keys(surfaces) -> tuple[str, ...]:
    """The row keys of each surface's own motion, surface by surface (:data:`OWN_MOTION_PARTS`)."""
    return tuple(f"{surface}_{part}_share" for surface in surfaces for part in OWN_MOTION_PARTS)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A run's identification scored (arrays (checkpoints, p) at ``times_s``, the last being the end).

    Attributes
    ----------
    names : tuple of str
    sensitive : ndarray of bool (p,)
    times_s : ndarray
        The checkpoints the run reached, and its end.
    trim : ndarray (checkpoints, p)
        The trim linearisation's values, of the aircraft as it is at each checkpoint (after a loss
        of aileron effectiveness, with the loss in its aileron column).
    estimate, estimator_std, reachable, bound_std : ndarray (checkpoints, p)
        The estimate and sqrt(diag P) it reported; the reachable model; the equation-error bound.
        After a change of the aircraft the reachable model and the bound are those of the pairs
        flown since (:class:`FlownPairs`).
    filter_error_bound_std : ndarray (p,)
        The output-error (filter-error) bound at the end, about the reachable model.
    scale : ndarray (p,)
        RMS of the row's state change over RMS of the regressor: the error that mispredicts a
        typical step entirely.
    surface_rms_deg, sideslip_rms_deg : ndarray (m,), float
        RMS of the applied deflections and of the axis's range state (the
        sideslip; the angle of attack: ``range_state`` of :class:`flightid.axes.Axis`) over the run, deg.
    range_word : str
        What the range state is called in reports ("sideslip", "alpha").
    surfaces : tuple of str
        The inputs' names, in order.
    input_independent_share, input_commanded_share, input_fed_back_share : ndarray (m,)
        Each input's own motion over the pairs (module docstring), fractions of its variance.
    """

    names: tuple[str, ...]
    sensitive: np.ndarray
    times_s: np.ndarray
    trim: np.ndarray
    estimate: np.ndarray
    estimator_std: np.ndarray
    reachable: np.ndarray
    bound_std: np.ndarray
    filter_error_bound_std: np.ndarray
    scale: np.ndarray
    surface_rms_deg: np.ndarray
    sideslip_rms_deg: float
    input_independent_share: np.ndarray
    input_commanded_share: np.ndarray
    input_fed_back_share: np.ndarray
    range_word: str = "sideslip"
    surfaces: tuple[str, ...] = ("aileron", "rudder")

    def relative_error(self, *, against: str = "reachable") -> np.ndarray:
        reference = self.reachable if against == "reachable" else self.trim
        return np.abs(self.estimate - reference) / np.abs(reference)

    @property
    def scaled_error(self) -> np.ndarray:
        """The scale-aware error against the reachable model (module docstring)."""
        return np.abs(self.estimate - self.reachable) / self.scale

    @property
    def relative_bound(self) -> np.ndarray:
        return self.bound_std / np.abs(self.reachable)

    @property
    def error_over_bound(self) -> np.ndarray:
        return np.abs(self.estimate - self.reachable) / self.bound_std

    @property
    def identifiable(self) -> np.ndarray:
        return self.relative_bound < WITHIN

    @property
    def sensitive_names(self) -> list[str]:
        return [name for name, sensitive in zip(self.names, self.sensitive, strict=True) if sensitive]

    def worst_sensitive(self, values: np.ndarray) -> np.ndarray:
        """The largest of ``values`` (checkpoints, p) over the sensitive parameters, per checkpoint."""
        return np.max(values[:, self.sensitive], axis=1)

    def summary(self) -> dict:
        """The ``parameters`` additions and the ``identification`` table of ``summary.json`` (final values)."""
        end = -1
        return {
            "parameters": {
                "sensitive": self.sensitive_names,
                "trim": self.trim[end].tolist(),
                "reachable": self.reachable[end].tolist(),
                "relative_error_vs_reachable": self.relative_error()[end].tolist(),
                "estimator_std": self.estimator_std[end].tolist(),
                "bound_std": self.bound_std[end].tolist(),
                "filter_error_bound_std": self.filter_error_bound_std.tolist(),
                "identifiable": self.identifiable[end].tolist(),
                "scaled_error": self.scaled_error[end].tolist(),
                "scaled_bound": (self.bound_std[end] / self.scale).tolist(),
                "error_over_bound": self.error_over_bound[end].tolist(),
            },
            "identification": {
                "checkpoints_s": self.times_s.tolist(),
                "worst_sensitive_relative_error_vs_reachable": self.worst_sensitive(self.relative_error()).tolist(),
                "worst_sensitive_relative_error_vs_trim": self.worst_sensitive(
                    self.relative_error(against="trim")).tolist(),
                "worst_sensitive_relative_bound": self.worst_sensitive(self.relative_bound).tolist(),
                "median_scaled_error": np.median(self.scaled_error, axis=1).tolist(),
                "surface_rms_deg": self.surface_rms_deg.tolist(),
                f"{self.range_word}_rms_deg": self.sideslip_rms_deg,
                "input_independent_share": self.input_independent_share.tolist(),
                "input_commanded_share": self.input_commanded_share.tolist(),
                "input_fed_back_share": self.input_fed_back_share.tolist(),
            },
        }

    def row(self) -> dict[str, float]:
        """Flat figures for a results table: per checkpoint of :data:`CHECKPOINTS_S` (NaN where the
        run was shorter), the worst sensitive relative error against the reachable model, its
        bound, whether the sensitive ones are all within 10 %, the median scale-aware error, and
        each parameter's relative error and relative bound; at the end, each parameter's reachable
        value, scale-aware error and error over bound; the excitation's cost; the surfaces' own motion."""
        relative, relative_bound, scaled = self.relative_error(), self.relative_bound, self.scaled_error
        figures = {"worst_sensitive_error": self.worst_sensitive(relative),
                   "worst_sensitive_bound": self.worst_sensitive(relative_bound),
                   "sensitive_within_10pct": np.all(relative[:, self.sensitive] < WITHIN, axis=1),
                   "median_scaled_error": np.median(scaled, axis=1),
                   **{f"relative_error_vs_reachable_{n}": relative[:, j] for j, n in enumerate(self.names)},
                   **{f"relative_bound_{n}": relative_bound[:, j] for j, n in enumerate(self.names)}}
        reached = {float(t): i for i, t in enumerate(self.times_s)}
        row = {}
        for t in CHECKPOINTS_S:
            i = reached.get(t)
            row.update({f"{key}_at_{t:g}s": float(values[i]) if i is not None else np.nan
                        for key, values in figures.items()})
        error_over_bound = self.error_over_bound
        for j, name in enumerate(self.names):
            row[f"reachable_{name}"] = float(self.reachable[-1, j])
            row[f"scaled_error_{name}"] = float(scaled[-1, j])
            row[f"error_over_bound_{name}"] = float(error_over_bound[-1, j])
        row.update(sensitive_parameters=" ".join(self.sensitive_names),
                   sensitive_within_10pct=int(figures["sensitive_within_10pct"][-1]),
                   median_scaled_error=float(figures["median_scaled_error"][-1]),
                   worst_sensitive_error=float(figures["worst_sensitive_error"][-1]),
                   worst_sensitive_bound=float(figures["worst_sensitive_bound"][-1]),
                   **{f"{surface}_rms_deg": float(rms) for surface, rms in zip(self.surfaces, self.surface_rms_deg,
                                                                               strict=True)},
                   **{f"{self.range_word}_rms_deg": self.sideslip_rms_deg})
        shares = np.stack([self.input_independent_share, self.input_commanded_share, self.input_fed_back_share],
                          axis=1)                                 # (surfaces, parts): the keys' order
        row.update(zip(own_motion_keys(self.surfaces), shares.ravel().tolist(), strict=True))
        return row


@dataclass(frozen=True, eq=False)
class FlownPairs:
    """A run's training flight as the identifier's pairs, and what counts at each checkpoint.

    Attributes
    ----------
    x : ndarray (N+1, n)
        The true states.
    u : ndarray (N+1, m)
        Row k: the input of the pair (k-1, k) as the identifier was given it (NaN at row 0).
    ends : ndarray of int
        The rows k whose pair (k-1, k) the identifier absorbed.
    times_s : ndarray
        The checkpoints the run reached (:data:`CHECKPOINTS_S`), and its end.
    rows : ndarray of int
        The history row at each checkpoint.
    first, last : ndarray of int
        The pairs (indices into ``ends``) that count at each checkpoint: ``first:last``. After a
        change of the aircraft's model (:meth:`~flightid.testbed.faults.Faults.model_change_time_s`)
        only the pairs that start at or after it: the aircraft as it is then.
    change_row : int
        The first row of the changed aircraft (N+1 when it never changed).
    """

    x: np.ndarray
    u: np.ndarray
    ends: np.ndarray
    times_s: np.ndarray
    rows: np.ndarray
    first: np.ndarray
    last: np.ndarray
    change_row: int

    @property
    def phi(self) -> np.ndarray:
        """[x(k-1); u(k-1)] of every absorbed pair (pairs, n+m)."""
        return np.hstack([self.x[self.ends - 1], self.u[self.ends]])

    @property
    def x_next(self) -> np.ndarray:
        return self.x[self.ends]

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, u) of the flight at the end, from the change on when the aircraft changed."""
        start = self.change_row if self.change_row < len(self.x) - 1 else 0
        return self.x[start:], self.u[start + 1:]

    @classmethod
    def of(cls, result) -> FlownPairs:
        truth, columns, history = result.truth, result.columns, result.history
        x = history[:, [columns.index(f"true_{s}") for s in truth.state_names]]
        u = history[:, [columns.index(f"input_{i}") for i in truth.input_names]]
        time_s = result.column("time_s")
        ends = np.flatnonzero(result.column("identified") > 0)           # pair (k - 1, k) absorbed at k
        ends = ends[ends > 0]
        times = np.array([t for t in CHECKPOINTS_S if t < time_s[-1] - 1e-9] + [time_s[-1]])
        rows = np.searchsorted(time_s, times - 1e-9)
        change_row = int(np.searchsorted(time_s, result.scenario.faults.model_change_time_s - 1e-9))
        last = np.searchsorted(ends, rows, side="right")                  # pairs absorbed by then
        after_change = int(np.searchsorted(ends - 1, change_row))         # the first pair starting there
        first = np.where(rows >= change_row, np.minimum(after_change, last), 0)
        return cls(x=x, u=u, ends=ends, times_s=times, rows=rows, first=first, last=last, change_row=change_row)


def evaluate(result) -> Evaluation:
    """Score a :class:`~flightid.testbed.records.RunResult` (module docstring)."""
    structure: ParameterStructure = result.structure
    truth, columns = result.truth, result.columns
    axis = truth.axis_spec
    flown = FlownPairs.of(result)
    x, phi, x_next = flown.x, flown.phi, flown.x_next
    n = structure.n_states
    reachable = np.array([reachable_fit(structure, phi[a:b], x_next[a:b])
                          for a, b in zip(flown.first, flown.last, strict=True)])
    changed = result.scenario.faults.aircraft_at(math.inf)
    trim = np.array([structure.unknowns(changed.changed_model(truth.theta, n_states=n)) if row >= flown.change_row
                     else result.true_parameters for row in flown.rows])
    final = reachable[-1]
    theta = structure.theta_from(np.where(np.isfinite(final), final, trim[-1]))
    noise_var = np.asarray(result.scenario.noise_model_std_si) ** 2
    bound = np.full(reachable.shape, np.inf)
    for start in np.unique(flown.first):                   # the information of each aircraft's own pairs
        information = equation_error_information(structure, phi[start:], flown.ends[start:] - 1,
                                                 noise_var=noise_var, A=theta[:, :n])
        for i in np.flatnonzero((flown.first == start) & (flown.last > start)):
            bound[i] = bound_std(information[flown.last[i] - start - 1])
    x_flown, u_flown = flown.trajectory()
    filter_error = bound_std(filter_error_information(
        structure, theta[:, :n], theta[:, n:], x_flown, u_flown, noise_var=noise_var,
        process_var=(DEFAULT_STATE_PROCESS_FRACTION**2) * noise_var))
    step_rms = np.sqrt(np.mean((x_next - phi[:, :n]) ** 2, axis=0))  # per state
    regressor_rms = np.sqrt(np.mean(phi**2, axis=0))
    scale = step_rms[structure.rows] / regressor_rms[structure.cols]
    command_columns = [f"model_{s}" for s in truth.state_names] + [f"{kind}_{i}" for kind in ("pilot", "excitation")
                                                                    for i in truth.input_names]
    at_pairs = result.history[flown.ends - 1]
    own, commanded, fed_back = input_own_motion(
        phi[:, n:], state=phi[:, :n], commands=at_pairs[:, [columns.index(c) for c in command_columns]],
        filter_error=at_pairs[:, [columns.index(f"estimated_{s}") for s in truth.state_names]] - phi[:, :n])
    estimates = result.history[:, [columns.index(name) for name in structure.names]]
    stds = result.history[:, [columns.index(f"std_{name}") for name in structure.names]]
    applied = result.history[:, [columns.index(f"control_{i}") for i in truth.input_names]]
    rows = flown.rows
    return Evaluation(
        names=structure.names, sensitive=np.isin(structure.names, sensitive_parameters(result.scenario)),
        times_s=flown.times_s,
        trim=trim, estimate=estimates[rows], estimator_std=stds[rows], reachable=reachable,
        bound_std=bound, filter_error_bound_std=filter_error, scale=scale,
        surface_rms_deg=np.degrees(np.sqrt(np.mean(applied**2, axis=0))),
        sideslip_rms_deg=float(np.degrees(np.sqrt(np.mean(x[:, truth.state_names.index(axis.range_state[0])] ** 2)))),
        range_word=axis.range_state[1], surfaces=truth.input_names,
        input_independent_share=own, input_commanded_share=commanded, input_fed_back_share=fed_back,
    )


def evaluation_of(result) -> Evaluation:
    """:func:`evaluate` of ``result``, computed once per run (its summary, the plots and a
    campaign's row all use it)."""
    if "evaluation" not in result.figures:
        result.figures["evaluation"] = evaluate(result)
    return result.figures["evaluation"]


def scored_summary(result) -> dict:
    """The keys of ``summary.json``: the run's own summary with its identification scored (the
    parameters against the trim and reachable models and the bound; the pairs' information)."""
    summary = result.summary()
    if result.identified_any:
        scored = evaluation_of(result).summary()
        summary["parameters"].update(scored["parameters"])
        summary["identification"] = scored["identification"]
    return summary


def input_own_motion(u: np.ndarray, *, state: np.ndarray, commands: np.ndarray,
                     filter_error: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each input's own motion: how much of its variance the true state leaves unexplained, and
    what of that the commands and then the state filter's error explain (least squares, one fit
    over all samples).

    Parameters
    ----------
    u : ndarray (N, m)
        The inputs at the samples.
    state, commands, filter_error : ndarray (N, n), (N, c), (N, n)
        The true state, the commanded signals and x(k|k) - x(k) at the same samples.

    Returns
    -------
    independent, commanded, fed_back : ndarray (m,)
        1 - R^2 of u_i on the state (and a constant); the R^2 the commands add; the R^2 the
        filter's error adds to both. All 0 for an input that does not move.
    """
    ones = np.ones((len(u), 1))

    def unexplained(*regressors):
        design = np.hstack([ones, *regressors])
        residual = u - design @ np.linalg.lstsq(design, u, rcond=None)[0]
        return np.sum(residual**2, axis=0)

    total = unexplained()
    total = np.where(total > 1e-12 * np.sum(u**2, axis=0), total, np.inf)   # below that: rounding, not motion
    nested = [unexplained(state), unexplained(state, commands), unexplained(state, commands, filter_error)]
    # Nested fits explain more each; rounding alone could make a difference -1e-17.
    return (nested[0] / total, np.maximum(nested[0] - nested[1], 0.0) / total,
            np.maximum(nested[1] - nested[2], 0.0) / total)
