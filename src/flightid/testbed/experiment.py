"""The run's designed excitation: its signal, where it enters the loop, and when it stops.

The input (:func:`flightid.identification.excitation.designed_input`) enters either through the
reference model's input, as commanded motion the loop follows, or at the surfaces after the
control law and before the limits, the flight-test way (the feedback then opposes part of it).
With ``until_identified`` it stops once the data so far determine every sensitive parameter
(:mod:`flightid.testbed.sensitivity`, the loop's parts name them) to
``target_relative_std``: an on-line equation-error information from the *filtered* states (the
loop does not know the true ones), sqrt(diag I^-1) / |q|.
"""

from __future__ import annotations

import numpy as np

from flightid.identification.excitation import designed_input
from flightid.identification.information import bound_std
from flightid.identification.structure import ParameterStructure, regressor, state_matrix
from flightid.testbed.scenario import Excitation


class Experiment:
    """The excitation of one run (from the ``[excitation]`` table)."""

    def __init__(self, settings: Excitation, *, n_samples: int, dt: float, structure: ParameterStructure,
                 peaks_si: np.ndarray,
                 noise_var: np.ndarray, sensitive: tuple[str, ...] = ()) -> None:
        self.settings = settings
        #: (N+1, m) the designed input at each sample, rad (zeroed from where it stops)
        self.signal = designed_input(settings.kind, times_s=np.arange(n_samples + 1) * dt,
                                     peak_amplitudes=peaks_si, period_s=settings.period_s,
                                     band_hz=tuple(settings.band_hz), sample_time_s=dt, start_s=settings.start_s,
                                     end_s=settings.end_s)
        self.at_reference = settings.enters == "reference"
        self.active = settings.kind != "none"
        self.watching = self.active and settings.until_identified
        self._structure, self._noise_var = structure, noise_var
        self._sensitive = [i for i, name in enumerate(structure.names) if name in sensitive]
        self._information = np.zeros((structure.n_unknowns,) * 2)
        self._stop_k = n_samples + 1

    def stop_input(self, k: int, index: int) -> bool:
        """No more excitation on input ``index`` after sample k (its surface is stuck); whether
        there was any left to stop."""
        left = bool(np.any(self.signal[k + 1:, index]))
        self.signal[k + 1:, index] = 0.0
        return left

    def after_identification(self, k: int, *, phi_estimated: np.ndarray, q: np.ndarray) -> str | None:
        """With ``until_identified``: add the pair's information; the event text when it stops."""
        if not (self.watching and k < self._stop_k and np.all(np.isfinite(phi_estimated))):
            return None
        s = self._structure
        A = state_matrix(s, q)
        W = np.linalg.inv(np.diag(self._noise_var) + (A * self._noise_var) @ A.T)   # (R + A R A^T)^-1
        C = regressor(s, phi_estimated)
        self._information += C.T @ W @ C
        relative = bound_std(self._information)[self._sensitive] / np.abs(q[self._sensitive])
        if not np.all(relative < self.settings.target_relative_std):
            return None
        self._stop_k = k + 1
        self.signal[k + 1:] = 0.0
        return (f"identified: every sensitive parameter's bound below {100 * self.settings.target_relative_std:g} % "
                f"(worst {100 * relative.max():.1f} %); excitation stopped")
