"""The interface every plant offers the closed loop."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from flightid.aircraft.flight import AircraftState


class Plant(ABC):
    """A lateral plant sampled every ``dt``: true state (p, r, beta, phi) as perturbations from trim.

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
    def lateral_state(self) -> np.ndarray:
        """True (p, r, beta, phi), rad/s and rad, perturbation from trim."""

    @abstractmethod
    def step(self, *, surfaces_rad: np.ndarray,
             on_substep: Callable[[AircraftState], None] | None = None) -> np.ndarray:
        """Hold the surfaces for one sample; return the new lateral state.

        ``on_substep`` receives the full aircraft state at the plant's own finer rate
        (telemetry); the plant computes those states only when it is given.
        """

    @abstractmethod
    def state(self) -> AircraftState:
        """The full aircraft state now (position, attitude, airspeed), for records and telemetry."""
