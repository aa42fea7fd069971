"""The interface every plant offers the closed loop."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from flightid.aircraft.flight import AircraftState


class Plant(ABC):
    """A plant of one axis sampled every ``dt``: the true state of its model ((p, r, beta, phi) or
    (V, alpha, q, theta)) as perturbations from trim.

    Attributes
    ----------
    dt : float
        Sample time, s.
    end_reason : str or None
        Why the plant can fly no further (non-finite state, left the envelope), else None.
    deflection : ndarray (m,)
        Each surface's mean deflection over the last :meth:`step`, rad: what a surface position
        sensor reports of the sample, after the actuator (the command itself on the linear plant).
    """

    dt: float
    end_reason: str | None = None
    deflection: np.ndarray

    @abstractmethod
    def model_state(self) -> np.ndarray:
        """The true state of the axis's model, SI units, perturbation from trim."""

    @abstractmethod
    def step(self, *, surfaces_rad: np.ndarray,
             on_substep: Callable[[AircraftState], None] | None = None) -> np.ndarray:
        """Hold the inputs for one sample; return the new state.

        ``on_substep`` receives the full aircraft state at the plant's own finer rate
        (telemetry); the plant computes those states only when it is given.
        """

    @abstractmethod
    def state(self) -> AircraftState:
        """The full aircraft state now (position, attitude, airspeed), for records and telemetry."""
