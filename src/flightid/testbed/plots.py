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
