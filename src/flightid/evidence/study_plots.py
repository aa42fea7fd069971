"""Figures of the open-loop study (:mod:`flightid.evidence.study`): accuracy against the number of
updates, the bias reduction, accuracy against the noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightid.evidence.plots import legend_below, legend_beside, new_figure, save_figure


def plot_mse_against_updates(result, *, path: Path) -> Path:
    """Mean normalised squared error against the number of updates, log-log, with the 1/k line."""
    scales = result.config.noise_scales
    figure = new_figure((5.8 * len(scales), 3.8))
    axes = figure.subplots(1, len(scales), squeeze=False)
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
        legend_beside(axis)                                    # the slopes differ by panel
    axes[0, 0].set_ylabel("mean sum of ((q̂ - q) / q)²", fontsize=8)
    figure.suptitle("Mean-square convergence (Theorem 1 predicts slope -1)", fontsize=10)
    return save_figure(figure, path)


def plot_bias_reduction(result, *, names, path: Path) -> Path:
    """Mean ± std of the parameters ``names`` (the insensitive ones) at each horizon: MV with and
    without bias reduction, WLS, BCLS."""
    scale = 1.0 if 1.0 in result.config.noise_scales else result.config.noise_scales[0]
    variants = [v for v in ("mv", "mv_nobr", "wls", "bcls") if v in result.config.variants]
    names = [n for n in names if n in result.names]
    figure = new_figure((3.3 * len(names), 3.6))
    axes = figure.subplots(1, len(names), squeeze=False)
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
    legend_below(figure, axes[0, 0].get_legend_handles_labels()[0], columns=len(variants))
    figure.suptitle("Bias reduction on the insensitive parameters "
                    f"(mean ± std over runs, noise x{scale:g}; dashed: truth)",
                    fontsize=10)
    return save_figure(figure, path)


def plot_rmse_against_noise(result, *, path: Path) -> Path:
    """Mean over parameters of the normalised RMS error at the last horizon, against the noise scale."""
    figure = new_figure((6.8, 3.8))
    axis = figure.subplots()
    scales = np.asarray(result.config.noise_scales)
    for variant in result.config.variants:
        values = [np.mean(result.statistics(s, variant)["rmse"][-1] / np.abs(result.true)) for s in scales]
        axis.plot(scales, 100 * np.asarray(values), "o-", label=variant)
    axis.set_xlabel("noise scale (x default noise)")
    axis.set_ylabel("mean RMS error, % of |true|")
    axis.set_yscale("log")
    axis.set_title(f"Accuracy against noise at {result.config.horizons_s[-1]:g} s", fontsize=10)
    legend_beside(axis)
    return save_figure(figure, path)
