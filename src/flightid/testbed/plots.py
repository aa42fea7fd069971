"""Figures written into run folders (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightid.testbed.experiment import SENSITIVE_PARAMETERS


def _save(plt, figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _pyplot():
    # matplotlib takes half a second to import; only the commands that draw need it.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_validation(cases, *, state_names, path: Path) -> Path:
    """Nonlinear (solid) against linear (dashed) responses: one row per doublet, one column per state."""
    plt = _pyplot()
    figure, axes = plt.subplots(len(cases), len(state_names), figsize=(3.2 * len(state_names), 1.9 * len(cases)),
                                sharex=True, squeeze=False)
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
    axes[0, 0].legend(fontsize=7)
    figure.suptitle("Truth model against the nonlinear aircraft (deg, deg/s)", fontsize=10)
    return _save(plt, figure, path)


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


def plot_parameters(results: dict, *, path: Path) -> Path:
    """Parameter estimates against time (the paper's fig. 2; figs. 4, 5 overlay methods), each with
    +-2 sigma from its estimator's own P (shaded); the trim model's value (dashed), the reachable
    model's (dotted) and +-2 of its equation-error bound at the end (grey band). Robust y-limits:
    a transient far off does not flatten the other lines."""
    plt = _pyplot()
    first = next(iter(results.values()))
    names = first.parameter_names
    evaluation = first.evaluation() if first.identified_any else None
    columns = 4
    rows = int(np.ceil(len(names) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(3.4 * columns, 2.3 * rows), sharex=True, squeeze=False)
    for index, name in enumerate(names):
        axis = axes.flat[index]
        shown = []
        for colour, (label, result) in enumerate(results.items()):
            t, value, std = result.column("time_s"), result.column(name), result.column(f"std_{name}")
            axis.plot(t, value, lw=1.0, color=f"C{colour}", label=label)
            axis.fill_between(t, value - 2 * std, value + 2 * std, color=f"C{colour}", alpha=0.15, lw=0)
            shown.append(value[len(value) // 10:])
        reachable, bound = ((evaluation.reachable[-1, index], evaluation.bound_std[-1, index]) if evaluation
                            else (np.nan, np.nan))
        end = first.column("time_s")[-1]
        axis.axhline(first.true_parameters[index], color="k", ls="--", lw=0.8, label="trim model")
        if np.isfinite(reachable):
            axis.axhline(reachable, color="0.3", ls=":", lw=1.0, label="reachable")
            if np.isfinite(bound):
                axis.fill_between([0.8 * end, end], reachable - 2 * bound, reachable + 2 * bound, color="0.5",
                                  alpha=0.35, lw=0, label="reachable +-2 bound")
        for time_s, text in first.events:
            if text.startswith("fault:") or "change suspected" in text:
                axis.axvline(time_s, color="r" if text.startswith("fault:") else "0.6", lw=0.7, ls="-.",
                             label=("fault" if text.startswith("fault:") else "change detected"))
        axis.set_ylim(*robust_limits(shown, keep=[first.true_parameters[index], reachable - 2 * bound,
                                                   reachable + 2 * bound]))
        axis.set_title(f"{name}{' (sensitive)' if name in SENSITIVE_PARAMETERS else ''}", fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names):]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    axes.flat[0].legend(unique.values(), unique.keys(), fontsize=6)
    figure.suptitle("Parameter estimates +-2 sigma (discrete [A B], per sample; dashed: trim model, dotted: "
                    "reachable model, grey: +-2 bound; vertical: faults and detected changes)", fontsize=9)
    return _save(plt, figure, path)


def plot_roll_rate(results: dict, *, path: Path) -> Path:
    """Roll rate and bank of the aircraft and of the reference model (the paper's fig. 3)."""
    plt = _pyplot()
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    first = next(iter(results.values()))
    t = first.column("time_s")
    top.plot(t, np.degrees(first.column("model_p")), "k", lw=1.2, label="reference model")
    for label, result in results.items():
        top.plot(result.column("time_s"), np.degrees(result.column("true_p")), lw=0.9, label=f"aircraft ({label})")
        bottom.plot(result.column("time_s"), np.degrees(result.column("true_phi")), lw=0.9,
                    label=f"aircraft ({label})")
    bottom.plot(t, np.degrees(first.column("model_phi")), "k", lw=1.2, label="reference model")
    top.set_ylabel("roll rate p (deg/s)")
    bottom.set_ylabel("bank phi (deg)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8, loc="upper right")
    top.set_title("Model following: aircraft against reference model", fontsize=10)
    return _save(plt, figure, path)


def plot_surfaces(result, *, path: Path) -> Path:
    """Aileron and rudder as applied to the aircraft (after excitation, faults and limits), the
    designed excitation in them, and the surface limits, in degrees; sideslip below."""
    plt = _pyplot()
    truth = result.truth
    figure, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    t = result.column("time_s")
    for axis, name, limit in zip(axes[:2], truth.input_names, truth.input_limits_rad, strict=True):
        axis.plot(t, np.degrees(result.column(f"control_{name}")), lw=0.9, label="applied")
        axis.plot(t, np.degrees(result.column(f"excitation_{name}")), lw=0.8, alpha=0.8, label="excitation")
        for sign in (-1, 1):
            axis.axhline(sign * np.degrees(limit), color="r", ls="--", lw=0.7)
        axis.set_ylabel(f"{name} (deg)")
        axis.legend(fontsize=7, loc="upper right")
    axes[2].plot(t, np.degrees(result.column("true_beta")), lw=0.9, label="aircraft")
    axes[2].plot(t, np.degrees(result.column("model_beta")), "k", lw=0.9, label="reference model")
    axes[2].set_ylabel("sideslip beta (deg)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(fontsize=7, loc="upper right")
    axes[0].set_title("Surfaces (dashed red: limits) and sideslip", fontsize=10)
    return _save(plt, figure, path)


def plot_mse_against_updates(result, *, path: Path) -> Path:
    """Mean normalised squared error against the number of updates, log-log, with the 1/k line."""
    plt = _pyplot()
    scales = result.config.noise_scales
    figure, axes = plt.subplots(1, len(scales), figsize=(4.2 * len(scales), 3.6), squeeze=False)
    for axis, scale in zip(axes[0], scales, strict=True):
        for variant in result.config.variants:
            mse = result.squared_error[scale][variant].mean(axis=0)
            k = np.arange(1, len(mse) + 1)
            axis.loglog(k, mse, lw=1.0, label=f"{variant} (slope {result.mse_slope(scale, variant):+.2f})")
        k = np.arange(1, max(len(v[0]) for v in result.squared_error[scale].values()) + 1)
        axis.loglog(k, 10 * k[0] / k, "k:", lw=0.8, label="1/k")
        axis.set_title(f"noise x{scale:g}", fontsize=9)
        axis.set_xlabel("updates", fontsize=8)
        axis.tick_params(labelsize=7)
        axis.legend(fontsize=6)
    axes[0, 0].set_ylabel("mean sum of ((q̂ - q) / q)²", fontsize=8)
    figure.suptitle("Mean-square convergence (Theorem 1 predicts slope -1)", fontsize=10)
    return _save(plt, figure, path)


def plot_bias_reduction(result, *, names, path: Path) -> Path:
    """Mean ± std of the parameters ``names`` (the insensitive ones) at each horizon: MV with and
    without bias reduction, WLS, BCLS."""
    plt = _pyplot()
    scale = 1.0 if 1.0 in result.config.noise_scales else result.config.noise_scales[0]
    variants = [v for v in ("mv", "mv_nobr", "wls", "bcls") if v in result.config.variants]
    names = [n for n in names if n in result.names]
    figure, axes = plt.subplots(1, len(names), figsize=(3.3 * len(names), 3.2), squeeze=False)
    horizons = np.asarray(result.config.horizons_s)
    for axis, name in zip(axes[0], names, strict=True):
        j = result.names.index(name)
        for offset, variant in enumerate(variants):
            q = result.q[scale][variant][:, :, j]
            axis.errorbar(np.arange(len(horizons)) + 0.08 * (offset - 1), q.mean(axis=0), yerr=q.std(axis=0, ddof=1),
                          fmt="o-", ms=3, lw=1, capsize=2, label=variant)
        axis.axhline(result.true[j], color="k", ls="--", lw=0.8)
        axis.set_xticks(np.arange(len(horizons)), [f"{h:g} s" for h in horizons])
        axis.set_title(name, fontsize=9)
        axis.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    figure.suptitle("Bias reduction on the insensitive parameters "
                    f"(mean ± std over runs, noise x{scale:g}; dashed: truth)",
                    fontsize=10)
    return _save(plt, figure, path)


def plot_rmse_against_noise(result, *, path: Path) -> Path:
    """Mean over parameters of the normalised RMS error at the last horizon, against the noise scale."""
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(5.5, 3.8))
    scales = np.asarray(result.config.noise_scales)
    for variant in result.config.variants:
        values = [np.mean(result.statistics(s, variant)["rmse"][-1] / np.abs(result.true)) for s in scales]
        axis.plot(scales, 100 * np.asarray(values), "o-", label=variant)
    axis.set_xlabel("noise scale (x default noise)")
    axis.set_ylabel("mean RMS error, % of |true|")
    axis.set_yscale("log")
    axis.set_title(f"Accuracy against noise at {result.config.horizons_s[-1]:g} s", fontsize=10)
    axis.legend(fontsize=7)
    return _save(plt, figure, path)


def plot_campaign(records: list[dict], rows: list[dict], *, path: Path) -> Path:
    """Per estimator: the median worst sensitive error against the reachable model over time, beside
    the median bound (dashed), and the tracking ratio of each run."""
    plt = _pyplot()
    figure, (error_axis, tracking_axis) = plt.subplots(1, 2, figsize=(12, 4))
    estimators = sorted({r["estimator"] for r in rows})
    columns = [c for c in rows[0] if c.startswith("worst_sensitive_error_at_")]
    times = np.array([float(c[len("worst_sensitive_error_at_"):-1]) for c in columns])
    for index, estimator in enumerate(estimators):
        mine = [r for r in rows if r["estimator"] == estimator]
        errors = np.array([[float(r[c]) for c in columns] for r in mine])
        bounds = np.array([[float(r[c.replace("error", "bound")]) for c in columns] for r in mine])
        reached = np.isfinite(errors).any(axis=0)
        color = f"C{index}"
        error_axis.plot(times[reached], 100 * np.nanmedian(errors[:, reached], axis=0), "o-", color=color,
                        label=estimator)
        error_axis.plot(times[reached], 100 * np.nanmedian(bounds[:, reached], axis=0), ":", color=color)
        tracking = np.array([float(r["tracking_ratio"]) for r in mine if r["tracking_ratio"] not in ("", "None")])
        tracking_axis.plot(np.full(len(tracking), index), tracking, "o", color=color, alpha=0.5)
    error_axis.set_xlabel("time (s)")
    error_axis.set_ylabel("worst of the 8 sensitive parameters (%)")
    error_axis.set_yscale("log")
    error_axis.set_title("median relative error against the reachable model (dotted: its bound)", fontsize=9)
    error_axis.legend(fontsize=7)
    tracking_axis.set_xticks(range(len(estimators)), estimators)
    tracking_axis.set_ylabel("roll-rate RMS error / model RMS after 15 s")
    tracking_axis.set_title("tracking, each run", fontsize=9)
    return _save(plt, figure, path)


def plot_prediction(validation, models: dict, *, path: Path, title: str = "") -> Path:
    """What the models predict on the validation set: for the first flight of each group, each
    state as flown (black) and each model's segment simulation (restarted from the true state at
    the faint vertical lines), the fit % of the flight in the legend."""
    from flightid.identification.prediction import simulate_segments, simulation_fit

    plt = _pyplot()
    flights = [next(f for f in validation.flights if f.manoeuvre.group == group and f.end_reason == "completed")
               for group in validation.groups]
    names = validation.state_names
    n = len(names)
    figure, axes = plt.subplots(len(flights), n, figsize=(3.6 * n, 2.4 * len(flights)), sharex=True, squeeze=False)
    L = validation.segment_samples
    for row, flight in enumerate(flights):
        t = np.arange(len(flight.x)) * validation.dt
        for column, name in enumerate(names):
            axis = axes[row, column]
            axis.plot(t, np.degrees(flight.x[:, column]), "k", lw=1.2, label="flown")
            for colour, (label, theta) in enumerate(models.items()):
                A, B = theta[:, :n], theta[:, n:]
                x_hat = simulate_segments(A, B, flight.x, flight.u, segment_samples=L)
                fit = simulation_fit(A, B, flight.x, flight.u, segment_samples=L)[column]
                axis.plot(t, np.degrees(x_hat[:, column]), color=f"C{colour}", lw=0.9, label=f"{label}: {fit:.0f} %")
            for start in t[::L][1:]:
                axis.axvline(start, color="0.8", lw=0.6, zorder=0)
            axis.set_title(f"{flight.manoeuvre.group}: {name}", fontsize=9)
            axis.legend(fontsize=6, loc="upper right")
            axis.tick_params(labelsize=7)
        axes[row, 0].set_ylabel(flight.manoeuvre.label, fontsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    figure.suptitle(f"{title}Validation flights (deg, deg/s) and the models' predictions, simulated in "
                    f"{L} sample segments from the true state", fontsize=9)
    return _save(plt, figure, path)
