"""A flight with fixed gains: the model-following law designed once on the trim model, flown on the
true state without measurement noise, in calm air. The validation flights and the choice of the
sensitive parameters both fly it."""

from __future__ import annotations

import dataclasses

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.control.model_following import ModelFollowingController
from flightid.identification.excitation import designed_input
from flightid.testbed.faults import FaultInjector, Faults
from flightid.testbed.parts import make_plant, pilot_for, reference_model_for
from flightid.testbed.scenario import Scenario


@dataclasses.dataclass(frozen=True, eq=False)
class FixedGainFlight:
    """The true state x (N+1, n) and the identifier's input u (N, m) of a fixed-gain flight;
    ``end_reason`` is "completed" or why it stopped (then x and u end there)."""

    x: np.ndarray
    u: np.ndarray
    end_reason: str = "completed"


def fly_fixed_gains(scenario: Scenario, truth: TruthModel, *, kind: str, amplitude_deg, period_s: float,
                    band_hz: tuple[float, float], duration_s: float, aircraft: Faults) -> FixedGainFlight:
    """Fly the pilot's wave and the designed input ``kind`` (peaks ``amplitude_deg``, window
    ``period_s``, band ``band_hz``), entering where ``scenario``'s excitation does, on its plant at
    its condition, the aircraft carrying the changes ``aircraft`` from the start. The input
    recorded is the one the identifier is given (``[estimator] input``)."""
    dt = truth.dt
    n_samples = int(round(duration_s / dt))
    plant = make_plant(dataclasses.replace(scenario, faults=Faults()), truth)
    reference = reference_model_for(scenario, truth)
    controller = ModelFollowingController(reference=reference, input_limits_rad=truth.input_limits_rad)
    gains = controller.adapt(A_hat=truth.A, B_hat=truth.B)
    faults = FaultInjector(aircraft, n_samples=n_samples, dt=dt, noise_std=np.zeros(len(truth.state_names)), seed=0)
    times = np.arange(n_samples + 1) * dt
    excitation = designed_input(kind, times_s=times, peak_amplitudes=np.radians(amplitude_deg), period_s=period_s,
                                band_hz=band_hz, sample_time_s=dt)
    at_reference = scenario.excitation.enters == "reference"
    pilot = pilot_for(scenario, n_samples=n_samples)
    form = scenario.estimator.input
    x = plant.model_state()
    x_model = np.zeros_like(x)
    states, inputs = [x], []
    for k in range(n_samples):
        u_model = pilot[k] + excitation[k] if at_reference else pilot[k]
        command = controller.command(gains, x_plant=x, x_model=x_model, u_model=u_model,
                                     excitation=None if at_reference else excitation[k])
        x = plant.step(surfaces_rad=faults.actuate(command.u, k))
        inputs.append(faults.surface_reading(deflection=plant.deflection, command=command.u, k=k, form=form))
        states.append(x)
        x_model = reference.step(x_model, u_model)
        if plant.end_reason:
            return FixedGainFlight(np.array(states), np.array(inputs), plant.end_reason)
    return FixedGainFlight(np.array(states), np.array(inputs))
