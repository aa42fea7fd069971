"""Figures written into run folders (matplotlib, no display needed).

Each run figure is drawn by a ``*_figure`` function that returns the matplotlib ``Figure`` (its
panels named, :func:`panels`) and written by the ``plot_*`` function beside it, which returns
the file's path. Every run figure's title says the flight condition (:func:`run_title`); where
the lines are the same in every panel, one legend below the panels names them.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from pathlib import Path

import numpy as np

from flightid.axes import STATE_WORDS
from flightid.evidence.evaluation import evaluation_of
from flightid.testbed.records import TRACKING_START_S
from flightid.testbed.sensitivity import sensitive_parameters

#: Legend and panel-text size (points).
LEGEND_FONTSIZE = 8


def new_figure(figsize: tuple[float, float]):
    # matplotlib takes half a second to import; only the commands that draw need it. A Figure
    # made without pyplot needs no backend and is freed with its last reference.
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def save_figure(figure, path: Path) -> Path:
    figure.savefig(path, dpi=110)
    return path


def legend_below(figure, handles, *, columns: int = 3) -> None:
    """One legend for the whole figure, below its panels."""
    figure.legend(handles=handles, loc="outside lower center", ncols=min(columns, len(handles)),
                  fontsize=LEGEND_FONTSIZE, frameon=False)


def legend_beside(axis) -> None:
    """The panel's own legend, outside it on the right (it hides no data)."""
    axis.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=LEGEND_FONTSIZE - 1, frameon=False)


def _suptitle(figure, what: str, results: dict, *, fontsize: float = 10) -> None:
    """The figure's title: what it shows, then the flight condition (:func:`run_title`), wrapped
    to the figure's width."""
    import textwrap

    width = int(figure.get_figwidth() * 120 / fontsize)     # characters across the figure, roughly
    figure.suptitle(textwrap.fill(what, width) + "\n" + textwrap.fill(run_title(results), width), fontsize=fontsize)


def panels(figure) -> dict:
    """The named panels of a figure drawn here, by name (each axis's gid): ``"a11"``,
    ``"roll_rate_error"``, ``"surface_aileron"``, ..."""
    return {axis.get_gid(): axis for axis in figure.axes if axis.get_gid()}


def run_title(results: dict) -> str:
    """The flight condition of the runs ``results`` (label: RunResult): aircraft, airframe, Mach and
    altitude, plant, estimator(s), seed and excitation, e.g. ``"f16 bare airframe, FC2 (Mach 0.9,
    3000 m), linear plant, estimator ekf, seed 0, multisine excitation through the reference model"``."""
    runs = list(results.values())
    truth, scenario = runs[0].truth, runs[0].scenario
    methods = list(dict.fromkeys(run.scenario.estimator.method for run in runs))
    seeds = list(dict.fromkeys(str(run.scenario.flight.seed) for run in runs))
    excitation = scenario.excitation
    entry = "through the reference model" if excitation.enters == "reference" else "at the surfaces"
    return (f"{truth.aircraft} {truth.airframe} airframe, {truth.condition.label}, {scenario.flight.plant} plant, "
            f"estimator{'s' if len(methods) > 1 else ''} {', '.join(methods)}, seed {', '.join(seeds)}, "
            + ("no designed excitation" if excitation.kind == "none" else f"{excitation.kind} excitation {entry}"))


def plot_validation(cases, *, state_names, path: Path) -> Path:
    """Nonlinear (solid) against linear (dashed) responses: one row per doublet, one column per state."""
    figure = new_figure((3.2 * len(state_names), 1.9 * len(cases) + 0.6))
    axes = figure.subplots(len(cases), len(state_names), sharex=True, squeeze=False)
    for row, case in enumerate(cases):
        for column, name in enumerate(state_names):
            axis = axes[row, column]
            axis.plot(case.time_s, np.degrees(case.nonlinear[:, column]), "C0", label="JSBSim")
            axis.plot(case.time_s, np.degrees(case.linear[:, column]), "C1--", label="linear")
            axis.set_title(f"{case.surface} {case.amplitude_deg:g}°: {name}  NRMSE {case.nrmse[column]:.2f}",
                           fontsize=8)
            axis.tick_params(labelsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    legend_below(figure, axes[0, 0].get_legend_handles_labels()[0])
    figure.suptitle("Truth model against the nonlinear aircraft (deg, deg/s)", fontsize=10)
    return save_figure(figure, path)


def robust_limits(series, *, keep, quantile: float = 0.05, margin: float = 0.25) -> tuple[float, float]:
    """y-limits that show most of every series and each value of ``keep`` (the reference values)
    without letting one estimator's large transient flatten the others: the ``quantile`` and
    ``1 - quantile`` of all values, widened to include ``keep``, plus ``margin`` of the span on
    each side."""
    values = np.concatenate([np.asarray(v, dtype=float).ravel() for v in series])
    values = values[np.isfinite(values)]
    keep = np.asarray(keep, dtype=float).ravel()
    keep = keep[np.isfinite(keep)]
    low, high = np.quantile(values, [quantile, 1.0 - quantile]) if values.size else (keep.min(), keep.max())
    low, high = min(low, keep.min()), max(high, keep.max())
    span = max(high - low, 0.05 * np.max(np.abs(keep)), 1e-6)
    return float(low - margin * span), float(high + margin * span)


def parameters_figure(results: dict, *, failed: Collection[str] = ()):
    """Parameter estimates against time (the paper's fig. 2; figs. 4, 5 overlay methods).

    Parameters
    ----------
    results : dict
        Label: RunResult, flown on one truth model (the first run's reference values are drawn).
    failed : collection of str
        Labels of runs that diverged or stopped early: drawn, but they do not set the y-limits and
        their band is not drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per parameter (named by it): each estimate with +-2 sigma from its estimator's own
        P (shaded, limited to the panel; with several runs, a band wider than the panel over most
        of the run is not drawn and the panel's title says so); the trim model's value (dashed);
        the reachable model (dotted) and +-2 of the equation-error bound (grey) at each checkpoint
        of the evaluation, through the checkpoints; faults and detected changes (vertical). Robust
        y-limits: a transient far off does not flatten the other lines.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    first = next(iter(results.values()))
    names = first.parameter_names
    evaluation = evaluation_of(first) if first.identified_any else None
    sensitive = sensitive_parameters(first.scenario)
    trusted = [label for label in results if label not in failed] or list(results)
    trim_times, trim_values = _trim_model_over_time(first)
    change_s = first.scenario.faults.model_change_time_s    # the checkpoints after it are another aircraft's
    band_alpha = 0.15 if len(results) < 3 else 0.07                  # overlapping bands stay see-through
    columns = 4
    rows = int(np.ceil(len(names) / columns))
    figure = new_figure((3.4 * columns, 2.3 * rows + 1.3))
    axes = figure.subplots(rows, columns, sharex=True, squeeze=False)
    events = [(time_s, text) for time_s, text in first.events
              if text.startswith("fault:") or "change suspected" in text]
    for index, name in enumerate(names):
        axis = axes.flat[index]
        axis.set_gid(name)
        shown = []
        for colour, (label, result) in enumerate(results.items()):
            value = result.column(name)
            axis.plot(result.column("time_s"), value, lw=1.0, color=f"C{colour}")
            if label in trusted:
                shown.append(value[len(value) // 10:])
        axis.plot(trim_times, trim_values[:, index], color="k", ls="--", lw=0.8)
        keep = list(trim_values[:, index])
        if evaluation is not None:
            reachable, bound = evaluation.reachable[:, index], evaluation.bound_std[:, index]
            for aircraft in (evaluation.times_s < change_s, evaluation.times_s >= change_s):
                _draw_checkpoints(axis, evaluation.times_s[aircraft], reachable[aircraft], bound[aircraft])
            keep += [reachable[-1] - 2 * bound[-1], reachable[-1] + 2 * bound[-1]]
        for time_s, text in events:
            axis.axvline(time_s, color="r" if text.startswith("fault:") else "0.6", lw=0.7, ls="-.")
        low, high = robust_limits(shown, keep=keep)
        axis.set_ylim(low, high)
        too_wide = []
        for colour, (label, result) in enumerate(results.items()):
            if label not in trusted:
                continue
            value, std = result.column(name), result.column(f"std_{name}")
            lower, upper = value - 2 * std, value + 2 * std
            later = slice(len(value) // 10, None)
            if len(results) > 1 and np.mean((lower[later] <= low) & (upper[later] >= high)) > 0.5:
                too_wide.append(label)
                continue
            axis.fill_between(result.column("time_s"), np.clip(lower, low, high), np.clip(upper, low, high),
                              color=f"C{colour}", alpha=band_alpha, lw=0)
        title = f"{name}{' (sensitive)' if name in sensitive else ''}"
        if too_wide:
            title += f"\nno band, wider than the panel: {', '.join(too_wide)}"
        axis.set_title(title, fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names):]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    checkpoints = ", ".join(f"{t:g}" for t in evaluation.times_s) if evaluation is not None else ""
    whose = f", {next(iter(results))}'s run" if len(results) > 1 else ""
    handles = [Line2D([], [], color=f"C{colour}", lw=1.0, label=label) for colour, label in enumerate(results)]
    handles += [Patch(color="C0" if len(results) == 1 else "0.6", alpha=0.15 if len(results) == 1 else 0.3,
                      label="+-2 sigma of the estimate (its estimator's own P" + (")" if len(results) == 1
                                                                                  else "; in its colour)")),
                Line2D([], [], color="k", ls="--", lw=0.8, label="trim model (JSBSim's linearisation)")]
    if evaluation is not None:
        handles += [Line2D([], [], color="0.3", ls=":", marker="o", ms=2.5,
                           label=f"reachable model at {checkpoints} s (noise-free fit of the pairs so far{whose})"),
                    Patch(color="0.5", alpha=0.35, label="reachable +-2 bound (equation-error Cramér-Rao bound of "
                                                         f"the pairs so far{whose})")]
    if any(text.startswith("fault:") for _, text in events):
        handles.append(Line2D([], [], color="r", ls="-.", lw=0.7, label="fault"))
    if any(not text.startswith("fault:") for _, text in events):
        handles.append(Line2D([], [], color="0.6", ls="-.", lw=0.7, label="change detected"))
    legend_below(figure, handles, columns=3)
    _suptitle(figure, "Parameter estimates (entries of the discrete [A B], per sample)", results)
    return figure


def plot_parameters(results: dict, *, path: Path, failed: Collection[str] = ()) -> Path:
    """Write :func:`parameters_figure` to ``path``."""
    return save_figure(parameters_figure(results, failed=failed), path)


def _draw_checkpoints(axis, times_s: np.ndarray, reachable: np.ndarray, bound: np.ndarray) -> None:
    """The reachable model (dotted, through the checkpoints) and +-2 of its bound (grey) of one aircraft."""
    finite = np.isfinite(bound) & np.isfinite(reachable)
    times_s, reachable, bound = times_s[finite], reachable[finite], bound[finite]
    if not len(times_s):
        return
    axis.plot(times_s, reachable, color="0.3", ls=":", lw=1.0, marker="o", ms=2.5)
    if len(times_s) == 1:                                   # one checkpoint: a band would have no width
        axis.errorbar(times_s, reachable, yerr=2 * bound, color="0.5", lw=2.0, capsize=3)
    else:
        axis.fill_between(times_s, reachable - 2 * bound, reachable + 2 * bound, color="0.5", alpha=0.35, lw=0)


def _trim_model_over_time(result) -> tuple[np.ndarray, np.ndarray]:
    """(times, values (times, p)) of the trim model's unknowns over the run: the aircraft as
    trimmed, and from a change of its model on (a loss of aileron effectiveness) the changed one."""
    time_s, trimmed, faults = result.column("time_s"), result.true_parameters, result.scenario.faults
    start, end, change = float(time_s[0]), float(time_s[-1]), faults.model_change_time_s
    if not change < end:
        return np.array([start, end]), np.vstack([trimmed, trimmed])
    structure = result.structure
    changed = structure.unknowns(faults.aircraft_at(math.inf).changed_model(result.truth.theta,
                                                                            n_states=structure.n_states))
    return np.array([start, change, change, end]), np.vstack([trimmed, trimmed, changed, changed])


def tracking_figure_name(axis) -> str:
    """The run folder's file of :func:`roll_rate_figure`: roll_rate.png, or pitch_rate.png."""
    return STATE_WORDS[axis.tracked_state].replace(" ", "_") + ".png"


def roll_rate_figure(results: dict):
    """Roll rate of the aircraft and of the reference model (the paper's fig. 3), the roll-rate
    error (aircraft minus reference model, shaded where tracking is scored: after
    :data:`~flightid.testbed.records.TRACKING_START_S`) and the bank angle; panels ``"roll_rate"``,
    ``"roll_rate_error"`` and ``"bank"``. On the longitudinal axis the pitch rate and the pitch:
    ``"pitch_rate"``, ``"pitch_rate_error"``, ``"pitch"``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    first = next(iter(results.values()))
    axis_spec = first.scenario.axis
    p, phi = axis_spec.tracked_state, axis_spec.kinematic_state
    rate, bank = STATE_WORDS[p], STATE_WORDS[phi]
    figure = new_figure((9.5, 7.8))
    rate_axis, error_axis, bank_axis = figure.subplots(3, 1, sharex=True)
    for axis, gid, ylabel in ((rate_axis, rate.replace(" ", "_"), f"{rate} {p} (deg/s)"),
                              (bank_axis, bank, f"{bank} {phi} (deg)"),
                              (error_axis, f"{rate.replace(' ', '_')}_error", f"{p} - {p}_model (deg/s)")):
        axis.set_gid(gid)
        axis.set_ylabel(ylabel, fontsize=9)
    t = first.column("time_s")
    rate_axis.plot(t, np.degrees(first.column(f"model_{p}")), "k", lw=1.2)
    bank_axis.plot(t, np.degrees(first.column(f"model_{phi}")), "k", lw=1.2)
    error_axis.axhline(0.0, color="k", lw=0.6)
    handles = [Line2D([], [], color="k", lw=1.2, label="reference model")]
    peak, peak_scored = 0.0, 0.0
    for colour, (label, result) in enumerate(results.items()):
        time_s, color = result.column("time_s"), f"C{colour}"
        error = np.degrees(result.column(f"true_{p}") - result.column(f"model_{p}"))
        rate_axis.plot(time_s, np.degrees(result.column(f"true_{p}")), lw=0.9, color=color)
        error_axis.plot(time_s, error, lw=0.9, color=color)
        bank_axis.plot(time_s, np.degrees(result.column(f"true_{phi}")), lw=0.9, color=color)
        scored = time_s >= TRACKING_START_S
        text = f"aircraft ({label})"
        if scored.any():
            rms = float(np.sqrt(np.mean(error[scored] ** 2)))
            model_rms = float(np.sqrt(np.mean(np.degrees(result.column(f"model_{p}")[scored]) ** 2)))
            text += f": RMS error after {TRACKING_START_S:g} s {rms:.2f} deg/s" + (
                f", {rms / model_rms:.3f} of the model's RMS" if model_rms > 0 else "")
            peak_scored = max(peak_scored, float(np.nanmax(np.abs(error[scored]))))
        peak = max(peak, float(np.nanmax(np.abs(error))) if len(error) else 0.0)
        handles.append(Line2D([], [], color=color, lw=0.9, label=text))
    error_title = f"{rate.replace(' ', '-')} error: aircraft minus reference model"
    if t[-1] > TRACKING_START_S:
        error_axis.axvspan(TRACKING_START_S, t[-1], color="0.88", lw=0, zorder=0, gid="tracking_scored")
        handles.append(Patch(color="0.88", label=f"tracking scored (after {TRACKING_START_S:g} s)"))
        error_title += f"; shaded: where tracking is scored, after {TRACKING_START_S:g} s"
        if peak > 3.0 * peak_scored > 0:
            error_axis.set_ylim(-1.4 * peak_scored, 1.4 * peak_scored)
            error_title += " (y-range: the scored part)"
    error_axis.set_title(error_title, fontsize=9)
    bank_axis.set_xlabel("time (s)", fontsize=9)
    legend_below(figure, handles, columns=2)
    _suptitle(figure, "Model following: aircraft against reference model", results)
    return figure


def plot_roll_rate(results: dict, *, path: Path) -> Path:
    """Write :func:`roll_rate_figure` to ``path``."""
    return save_figure(roll_rate_figure(results), path)


def surfaces_figure(result):
    """What the surfaces were asked and flew, in degrees, and the sideslip.

    Panels: ``"reference_input"``, the reference model's input (the pilot's, plus the designed
    excitation when it enters there: ``[excitation] enters = "reference"``); ``"surface_aileron"``
    and ``"surface_rudder"``, each surface's command (control law, plus the excitation when it
    enters at the surfaces, limited, then the actuator faults) held over each sample, and the
    identifier's input (the mean deflection the surface flew over the sample, or the command with
    ``[estimator] input = "command"``), with the travel limits; ``"sideslip"``.
    """
    truth = result.truth
    at_reference = result.scenario.excitation.enters == "reference"
    deflection = result.scenario.estimator.input == "deflection"
    figure = new_figure((10.5, 8.8))
    reference_axis, *surface_axes, sideslip_axis = figure.subplots(2 + len(truth.input_names), 1, sharex=True)
    t = result.column("time_s")
    reference_axis.set_gid("reference_input")
    for colour, name in enumerate(truth.input_names):
        pilot = np.degrees(result.column(f"pilot_{name}"))
        if at_reference:
            excitation = np.degrees(result.column(f"excitation_{name}"))
            reference_axis.plot(t, pilot + excitation, color=f"C{colour}", lw=0.9, drawstyle="steps-post",
                                label=f"{name}: pilot + excitation")
        reference_axis.plot(t, pilot, color=f"C{colour}", lw=0.9, ls=":" if at_reference else "-",
                            drawstyle="steps-post", label=f"{name}: pilot")
    reference_axis.set_ylabel("reference model's\ninput (deg)", fontsize=9)
    reference_axis.set_title("the reference model's input" + (", with the designed excitation" if at_reference
                                                               else " (the excitation enters at the surfaces)"),
                             fontsize=9)
    for axis, name, limit in zip(surface_axes, truth.input_names, truth.input_limits_rad, strict=True):
        axis.set_gid(f"surface_{name}")
        axis.plot(t, np.degrees(result.column(f"control_{name}")), color="C0", lw=1.2, drawstyle="steps-post",
                  label="command")
        axis.plot(t, np.degrees(result.column(f"input_{name}")), color="C1", lw=0.9, ls="--", drawstyle="steps-pre",
                  label="identifier's input:\n" + ("mean deflection over\nthe sample" if deflection
                                                   else "the command"))
        if not at_reference:
            axis.plot(t, np.degrees(result.column(f"excitation_{name}")), color="C2", lw=0.8, drawstyle="steps-post",
                      label="excitation (in the\ncommand)")
        for sign in (-1, 1):
            axis.axhline(sign * np.degrees(limit), color="r", ls="--", lw=0.7,
                         label=f"travel +-{np.degrees(limit):.1f} deg" if sign > 0 else None)
        axis.set_ylabel(f"{name} (deg)", fontsize=9)
    beta, word = result.scenario.axis.range_state
    sideslip_axis.set_gid(word)
    sideslip_axis.plot(t, np.degrees(result.column(f"true_{beta}")), lw=0.9, label="aircraft")
    sideslip_axis.plot(t, np.degrees(result.column(f"model_{beta}")), "k", lw=0.9, label="reference model")
    sideslip_axis.set_ylabel(f"{word} {beta} (deg)" if word != beta else f"{beta} (deg)", fontsize=9)
    sideslip_axis.set_xlabel("time (s)", fontsize=9)
    for axis in figure.axes:
        legend_beside(axis)
        axis.tick_params(labelsize=8)
    _suptitle(figure, f"Surfaces: the command and what the identifier was given; the {word}", {"": result})
    return figure


def plot_surfaces(result, *, path: Path) -> Path:
    """Write :func:`surfaces_figure` to ``path``."""
    return save_figure(surfaces_figure(result), path)


def plot_campaign(records: list[dict], columns: dict[str, np.ndarray], *, path: Path) -> Path:
    """Per estimator: the median worst sensitive error against the reachable model over time, beside
    the median bound (dashed), and the tracking ratio of each run (``columns`` as
    :meth:`~flightid.evidence.campaign.ResultsTable.columns_with` reads them)."""
    figure = new_figure((12, 4))
    error_axis, tracking_axis = figure.subplots(1, 2)
    estimators = sorted(set(columns["estimator"]))
    at = [c for c in columns if c.startswith("worst_sensitive_error_at_")]
    times = np.array([float(c[len("worst_sensitive_error_at_"):-1]) for c in at])
    for index, estimator in enumerate(estimators):
        mine = columns["estimator"] == estimator
        errors = np.column_stack([columns[c][mine] for c in at]) if at else np.empty((int(mine.sum()), 0))
        bounds = np.column_stack([columns[c.replace("error", "bound")][mine] for c in at]) if at else errors
        reached = np.isfinite(errors).any(axis=0)
        color = f"C{index}"
        error_axis.plot(times[reached], 100 * np.nanmedian(errors[:, reached], axis=0), "o-", color=color,
                        label=estimator)
        error_axis.plot(times[reached], 100 * np.nanmedian(bounds[:, reached], axis=0), ":", color=color)
        tracking = columns["tracking_ratio"][mine]
        tracking = tracking[np.isfinite(tracking)]
        tracking_axis.plot(np.full(len(tracking), index), tracking, "o", color=color, alpha=0.5)
    error_axis.set_xlabel("time (s)")
    error_axis.set_ylabel("worst sensitive parameter (%)")
    error_axis.set_yscale("log")
    error_axis.set_title("median relative error against the reachable model (dotted: its bound)", fontsize=9)
    legend_beside(error_axis)
    tracking_axis.set_xticks(range(len(estimators)), estimators)
    tracking_axis.set_ylabel("roll-rate RMS error / model RMS after 15 s")
    tracking_axis.set_title("tracking, each run", fontsize=9)
    return save_figure(figure, path)


def plot_prediction(validation, models: dict, *, path: Path, title: str = "") -> Path:
    """What the models predict on the validation set: for the first flight of each group, each
    state as flown (black) and each model's segment simulation (restarted from the true state at
    the faint vertical lines), the fit % of the flight in each panel's title in the legend's order;
    ``title``: a second line of the figure's title (the flight condition)."""
    from matplotlib.lines import Line2D

    from flightid.identification.prediction import simulate_segments, simulation_fit

    flights = [next(f for f in validation.flights if f.manoeuvre.group == group and f.end_reason == "completed")
               for group in validation.groups]
    names = validation.state_names
    n = len(names)
    figure = new_figure((3.6 * n, 2.4 * len(flights) + 1.0))
    axes = figure.subplots(len(flights), n, sharex=True, squeeze=False)
    L = validation.segment_samples
    for row, flight in enumerate(flights):
        t = np.arange(len(flight.x)) * validation.dt
        for column, name in enumerate(names):
            axis = axes[row, column]
            axis.set_gid(f"{flight.manoeuvre.group}_{name}")
            axis.plot(t, np.degrees(flight.x[:, column]), "k", lw=1.2)
            fits = []
            for colour, theta in enumerate(models.values()):
                A, B = theta[:, :n], theta[:, n:]
                x_hat = simulate_segments(A, B, flight.x, flight.u, segment_samples=L)
                fit = simulation_fit(A, B, flight.x, flight.u, segment_samples=L)[column]
                fits.append(f"{np.round(fit) + 0.0:.0f}")            # + 0.0: a fit of -0.3 shows as 0
                axis.plot(t, np.degrees(x_hat[:, column]), color=f"C{colour}", lw=0.9)
            for start in t[::L][1:]:
                axis.axvline(start, color="0.8", lw=0.6, zorder=0)
            axis.set_title(f"{flight.manoeuvre.group}: {name}, fit {' / '.join(fits)} %", fontsize=9)
            axis.tick_params(labelsize=7)
        axes[row, 0].set_ylabel(flight.manoeuvre.label, fontsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    handles = [Line2D([], [], color="k", lw=1.2, label="flown")]
    handles += [Line2D([], [], color=f"C{colour}", lw=0.9, label=label) for colour, label in enumerate(models)]
    handles.append(Line2D([], [], color="0.8", lw=0.6, label="a segment restarts from the true state"))
    legend_below(figure, handles, columns=len(handles))
    figure.suptitle(f"Validation flights (deg, deg/s) and the models' predictions, simulated in {L} sample segments "
                    f"from the true state (fit %: the models in the legend's order)" + (f"\n{title}" if title else ""),
                    fontsize=9)
    return save_figure(figure, path)
