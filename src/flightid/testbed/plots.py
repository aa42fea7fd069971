"""Figures written into run folders (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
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
            axis.set_title(f"{case.surface} {case.amplitude_deg:g}°: {name}  NRMSE {case.nrmse[column]:.2f}", fontsize=8)
            axis.tick_params(labelsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    figure.suptitle("Truth model against the nonlinear aircraft (deg, deg/s)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_parameters(results: dict, *, path: Path) -> Path:
    """Parameter estimates against time with the true values (the paper's fig. 2; figs. 4, 5 overlay methods)."""
    plt = _pyplot()
    first = next(iter(results.values()))
    names = first.parameter_names
    columns = 4
    rows = int(np.ceil(len(names) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.1 * rows), sharex=True, squeeze=False)
    for index, name in enumerate(names):
        axis = axes.flat[index]
        for label, result in results.items():
            axis.plot(result.column("time_s"), result.column(name), lw=1.0, label=label)
        axis.axhline(first.true_parameters[index], color="k", ls="--", lw=0.8, label="true")
        axis.set_title(name, fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names):]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("time (s)", fontsize=8)
    axes.flat[0].legend(fontsize=7)
    figure.suptitle("Parameter estimates (dashed: FC2 truth model)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_roll_rate(results: dict, *, path: Path) -> Path:
    """Roll rate of the aircraft and of the reference model (the paper's fig. 3)."""
    plt = _pyplot()
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    first = next(iter(results.values()))
    t = first.column("time_s")
    top.plot(t, np.degrees(first.column("model_p")), "k", lw=1.2, label="reference model")
    for label, result in results.items():
        top.plot(result.column("time_s"), np.degrees(result.column("true_p")), lw=0.9, label=f"aircraft ({label})")
        bottom.plot(result.column("time_s"), np.degrees(result.column("true_phi")), lw=0.9, label=f"aircraft ({label})")
    bottom.plot(t, np.degrees(first.column("model_phi")), "k", lw=1.2, label="reference model")
    top.set_ylabel("roll rate p (deg/s)")
    bottom.set_ylabel("bank phi (deg)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8, loc="upper right")
    top.set_title("Model following: aircraft against reference model", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
