"""Checking the linear truth model against the nonlinear JSBSim aircraft it came from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightid.aircraft.flight import JSBSimFlight
from flightid.aircraft.truth_model import TruthModel


@dataclass(frozen=True)
class ValidationCase:
    """One doublet flown on both models.

    Attributes
    ----------
    surface : str
        The surface flown: ``"aileron"``, ``"rudder"`` or ``"elevator"``.
    amplitude_deg : float
    time_s : (N+1,) ndarray
    inputs : (N, 2) ndarray
        The surface deflections JSBSim flew (each sample's mean, after the actuators), rad: the
        linear model is given them, as the identifier is (a rudder step reaches its command only
        part way through the first sample).
    nonlinear, linear : (N+1, 4) ndarray
        States (perturbations from trim) of JSBSim and of the truth model.
    nrmse : (4,) ndarray
        Per state, RMS of the difference over RMS of the nonlinear response.
    """

    surface: str
    amplitude_deg: float
    time_s: np.ndarray
    inputs: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    nrmse: np.ndarray


def doublet(*, amplitude_rad: float, dt: float, duration_s: float, start_s: float = 1.0,
            half_width_s: float = 1.0) -> np.ndarray:
    """+amplitude for ``half_width_s``, then -amplitude for as long, else zero: (N,) samples."""
    t = np.arange(int(round(duration_s / dt))) * dt
    return amplitude_rad * (
        ((t >= start_s - 1e-9) & (t < start_s + half_width_s - 1e-9)).astype(float)
        - ((t >= start_s + half_width_s - 1e-9) & (t < start_s + 2 * half_width_s - 1e-9)).astype(float)
    )


def simulate_linear(A: np.ndarray, B: np.ndarray, inputs: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """States of ``x(k+1) = A x(k) + B u(k)`` (paper eq. 1) from ``x0``: (N+1, n)."""
    states = np.zeros((len(inputs) + 1, A.shape[0]))
    if x0 is not None:
        states[0] = x0
    for k, u in enumerate(inputs):
        states[k + 1] = A @ states[k] + B @ u
    return states


def validate_truth_model(
    truth: TruthModel,
    *,
    amplitudes_deg: tuple[float, ...] | None = None,
    duration_s: float = 10.0,
) -> list[ValidationCase]:
    """Fly doublets of each surface at each amplitude (deg; default the axis's
    ``doublet_amplitudes``) on JSBSim and on ``truth``.

    Each case starts from a fresh trim at the model's flight condition, with the other axis held
    (the model assumes it stays at trim).
    """
    axis = truth.axis_spec
    if amplitudes_deg is None:
        amplitudes_deg = axis.doublet_amplitudes
    cases = []
    for surface_index, surface in enumerate(truth.input_names):
        for amplitude in amplitudes_deg:
            inputs = np.zeros((int(round(duration_s / truth.dt)), len(truth.input_names)))
            inputs[:, surface_index] = doublet(amplitude_rad=np.radians(amplitude), dt=truth.dt, duration_s=duration_s)
            flight = JSBSimFlight(condition=truth.condition, aircraft=truth.aircraft, airframe=truth.airframe,
                                  axis=truth.axis)
            nonlinear, flown = [flight.model_state()], []
            for u in inputs:
                flight.step(surfaces_rad=u, duration_s=truth.dt)
                nonlinear.append(flight.model_state())
                flown.append(flight.mean_deflection_rad)
            nonlinear, inputs = np.array(nonlinear), np.array(flown)
            linear = simulate_linear(truth.A, truth.B, inputs)
            scale = np.sqrt(np.mean(nonlinear**2, axis=0))
            nrmse = np.sqrt(np.mean((nonlinear - linear) ** 2, axis=0)) / np.where(scale > 0, scale, np.inf)
            cases.append(
                ValidationCase(surface, amplitude, np.arange(len(nonlinear)) * truth.dt, inputs, nonlinear, linear,
                               nrmse)
            )
    return cases
