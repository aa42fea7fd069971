"""Faults a flight can meet, injected into the closed loop (the ``[faults]`` scenario table).

Sensor faults act on the measurements y(k) = x(k) + eta(k):

- dropout: one state (or "all") reads NaN from ``dropout_start_s`` to ``dropout_end_s``;
- outliers: each state sample is, with probability ``outlier_rate``, off by ``outlier_size``
  noise standard deviations (random sign);
- stuck sensor: ``stuck_state`` keeps reading its value at ``stuck_start_s`` until ``stuck_end_s``.

Actuator faults act between the controller and the plant:

- loss of aileron effectiveness: from ``aileron_loss_time_s`` the aileron acts as if it deflected
  only ``aileron_effectiveness`` times the command (a step change in B's aileron column as the
  identifier sees it: the loss is aerodynamic, and the surface's position sensor still reads
  where the actuator went);
- stuck rudder: from ``rudder_stuck_time_s`` the rudder stays at ``rudder_stuck_deg`` (its
  position sensor reports it, so the identifier is given the stuck position).

Atmosphere (JSBSim plant only): ``turbulence_severity`` 1-7 turns on JSBSim's MIL-spec
(Dryden) turbulence model with ``turbulence_wind_20ft_m_s`` of wind at 20 ft.

Every key of the table, with its default (no fault)::

    [faults]                  # sensor, actuator and air faults; none by default
    dropout_state = ""        # the sensor that drops out (reads NaN): p, r, beta, phi or all; "" = none
    dropout_start_s = 0.0     # the dropout starts then
    dropout_end_s = 0.0       # and ends then
    outlier_rate = 0.0        # the probability of an outlier, per sample and state
    outlier_size = 10.0       # an outlier's size, random sign [noise standard deviations]
    stuck_state = ""          # the sensor that sticks at its reading: p, r, beta or phi; "" = none
    stuck_start_s = 0.0       # it sticks then
    stuck_end_s = 0.0         # and reads again then
    aileron_effectiveness = 1.0  # the aileron's effect after the loss, a fraction of what it was (0 to 2)
    aileron_loss_time_s = inf # the aileron loses its effectiveness then
    rudder_stuck_deg = 0.0    # where the rudder sticks
    rudder_stuck_time_s = inf # the rudder sticks then
    turbulence_severity = 0   # JSBSim's MIL-spec (Dryden) turbulence, 1 to 7; 0 = calm air (JSBSim plant only)
    turbulence_wind_20ft_m_s = 15.0  # the turbulence model's wind speed at 20 ft
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightid.errors import InputError

STATES = ("p", "r", "beta", "phi", "V", "alpha", "q", "theta")
NEVER = math.inf


@dataclass(frozen=True)
class Faults:
    """The ``[faults]`` table: the faults one flight meets (module docstring); none by default."""

    dropout_state: str = ""
    dropout_start_s: float = 0.0
    dropout_end_s: float = 0.0
    outlier_rate: float = 0.0
    outlier_size: float = 10.0
    stuck_state: str = ""
    stuck_start_s: float = 0.0
    stuck_end_s: float = 0.0
    aileron_effectiveness: float = 1.0
    aileron_loss_time_s: float = NEVER
    rudder_stuck_deg: float = 0.0
    rudder_stuck_time_s: float = NEVER
    turbulence_severity: int = 0
    turbulence_wind_20ft_m_s: float = 15.0

    def check_axis(self, where: str, *, state_names: tuple[str, ...], input_names: tuple[str, ...]) -> None:
        """Refuse a sensor fault on a state, or an actuator fault on a surface, the flight's axis lacks."""
        for key in ("dropout_state", "stuck_state"):
            value = getattr(self, key)
            if value not in ("", "all", *state_names):
                raise InputError(f"{where}: faults.{key} = {value!r}; expected one of this flight's states: "
                                 f"{', '.join(state_names)}")
        for surface, time_s in (("aileron", self.aileron_loss_time_s), ("rudder", self.rudder_stuck_time_s)):
            if math.isfinite(time_s) and surface not in input_names:
                raise InputError(f"{where}: the {surface} fault needs a flight on the lateral axis; this one's "
                                 f"inputs are {', '.join(input_names)}")

    def check(self, where: str) -> None:
        for key in ("dropout_state", "stuck_state"):
            value = getattr(self, key)
            if value not in ("", "all", *STATES) or (key == "stuck_state" and value == "all"):
                raise InputError(f"{where}: faults.{key} = {value!r}; expected one of: {', '.join(STATES)}"
                                 + (", all" if key == "dropout_state" else ""))
        if not 0.0 <= self.outlier_rate <= 1.0:
            raise InputError(f"{where}: faults.outlier_rate = {self.outlier_rate}; expected a probability 0 to 1")
        if not (math.isfinite(self.aileron_effectiveness) and 0.0 <= self.aileron_effectiveness <= 2.0):
            raise InputError(f"{where}: faults.aileron_effectiveness = {self.aileron_effectiveness}; expected 0 to 2")
        if not 0 <= self.turbulence_severity <= 7:
            raise InputError(f"{where}: faults.turbulence_severity = {self.turbulence_severity}; expected 0 (off) to 7")
        for key in ("dropout", "stuck"):
            start, end = getattr(self, f"{key}_start_s"), getattr(self, f"{key}_end_s")
            if end < start:
                raise InputError(f"{where}: faults.{key}_end_s = {end} is before {key}_start_s = {start}")

    @property
    def any(self) -> bool:
        return self != Faults()

    @property
    def model_change_time_s(self) -> float:
        """When the aircraft's model, in the form the identifier is given its inputs, changes (a
        loss of aileron effectiveness scales B's aileron column); infinite if never. A stuck
        rudder leaves the model as it was: its sensor reports where it is."""
        return self.aileron_loss_time_s if self.aileron_effectiveness != 1.0 else NEVER

    def aircraft_at(self, time_s: float) -> Faults:
        """The faults that change the aircraft itself (its actuators and surfaces, not its sensors
        or the air), as they are at ``time_s``, acting from the start: the aircraft as it is then."""
        loss = time_s >= self.aileron_loss_time_s and self.aileron_effectiveness != 1.0
        stuck = time_s >= self.rudder_stuck_time_s
        return Faults(aileron_effectiveness=self.aileron_effectiveness if loss else 1.0,
                      aileron_loss_time_s=0.0 if loss else NEVER,
                      rudder_stuck_deg=self.rudder_stuck_deg if stuck else 0.0,
                      rudder_stuck_time_s=0.0 if stuck else NEVER)

    def changed_model(self, theta: np.ndarray, *, n_states: int) -> np.ndarray:
        """[A B] (n, n+m) of an aircraft whose model was ``theta`` with these changes in it, as the
        identifier sees it: a loss of aileron effectiveness scales the aileron column of B."""
        if self.model_change_time_s == NEVER:
            return theta
        changed = np.array(theta, dtype=float)
        changed[:, n_states] *= self.aileron_effectiveness
        return changed

    def events(self) -> list[tuple[float, str]]:
        """(time, text) of each fault's onset, for the run's event log and telemetry."""
        events = []
        if self.dropout_state and self.dropout_end_s > self.dropout_start_s:
            events.append((self.dropout_start_s, f"fault: {self.dropout_state} sensor dropout"))
        if self.stuck_state and self.stuck_end_s > self.stuck_start_s:
            events.append((self.stuck_start_s, f"fault: {self.stuck_state} sensor stuck"))
        if math.isfinite(self.aileron_loss_time_s):
            events.append((self.aileron_loss_time_s, f"fault: aileron effectiveness {self.aileron_effectiveness:g}"))
        if math.isfinite(self.rudder_stuck_time_s):
            events.append((self.rudder_stuck_time_s, f"fault: rudder stuck at {self.rudder_stuck_deg:g} deg"))
        return events


class FaultInjector:
    """Applies :class:`Faults` sample by sample; its random draws come from the run's seed."""

    def __init__(self, faults: Faults, *, n_samples: int, dt: float, noise_std: np.ndarray, seed: int,
                 state_names: tuple[str, ...] = STATES[:4],
                 input_names: tuple[str, ...] = ("aileron", "rudder")) -> None:
        self.faults, self.dt = faults, dt
        faults.check_axis("faults", state_names=state_names, input_names=input_names)
        n = len(noise_std)
        rng = np.random.default_rng([seed, 7])          # independent of the measurement-noise stream
        self.spikes = np.zeros((n_samples + 1, n))
        if faults.outlier_rate > 0:
            hit = rng.random((n_samples + 1, n)) < faults.outlier_rate
            sign = np.where(rng.random((n_samples + 1, n)) < 0.5, -1.0, 1.0)
            self.spikes = hit * sign * faults.outlier_size * np.asarray(noise_std)
        self._dropped = _state_indices(faults.dropout_state, state_names)
        self._stuck = _state_indices(faults.stuck_state, state_names)
        self._stuck_value = None
        self._spiking = faults.outlier_rate > 0
        self._actuator_faults = math.isfinite(faults.aileron_loss_time_s) or math.isfinite(faults.rudder_stuck_time_s)

    def measure(self, y: np.ndarray, k: int) -> np.ndarray:
        """The measurement the loop receives at sample k (``y`` itself when no sensor fault acts)."""
        f, t = self.faults, k * self.dt
        if self._spiking:
            y = y + self.spikes[k]
        if self._dropped and f.dropout_start_s <= t < f.dropout_end_s:
            y = y.copy()
            y[self._dropped] = np.nan
        if self._stuck and f.stuck_start_s <= t < f.stuck_end_s:
            if self._stuck_value is None:
                self._stuck_value = y[self._stuck].copy()
            y = y.copy()
            y[self._stuck] = self._stuck_value
        return y

    def actuate(self, u: np.ndarray, k: int) -> np.ndarray:
        """The deflection the plant's actuators are driven to for the command u: a fraction of it on
        the aileron after a loss of effectiveness, the stuck position on a stuck rudder."""
        if not self._actuator_faults:
            return u
        f, t = self.faults, k * self.dt
        applied = u.copy()
        if t >= f.aileron_loss_time_s:
            applied[0] = u[0] * f.aileron_effectiveness
        if t >= f.rudder_stuck_time_s:
            applied[1] = math.radians(f.rudder_stuck_deg)
        return applied

    def surface_reading(self, *, deflection: np.ndarray, command: np.ndarray, k: int, form: str) -> np.ndarray:
        """What the identifier is given as the input of the sample from k.

        ``form="deflection"``: the surface position sensors, the plant's mean deflection over the
        sample. A loss of aileron effectiveness is aerodynamic, so the aileron's sensor reads where
        the actuator went, the plant's deflection over the effectiveness (the command itself at an
        effectiveness of 0, where the plant's deflection tells nothing). ``form="command"``: the
        command, but where a surface is stuck its sensor's position.
        """
        if form == "command":
            reading = command if not self._actuator_faults else command.copy()
            if k * self.dt >= self.faults.rudder_stuck_time_s:
                reading[1] = math.radians(self.faults.rudder_stuck_deg)
            return reading
        if not self._actuator_faults or k * self.dt < self.faults.aileron_loss_time_s:
            return deflection
        reading = deflection.copy()
        effectiveness = self.faults.aileron_effectiveness
        reading[0] = deflection[0] / effectiveness if effectiveness > 0 else command[0]
        return reading

    def follows_command(self, k: int) -> np.ndarray:
        """(m,) bool: whether each input's reading follows its command at sample k (not a stuck surface)."""
        follows = np.ones(2, dtype=bool)
        if k * self.dt >= self.faults.rudder_stuck_time_s:
            follows[1] = False
        return follows


def _state_indices(name: str, state_names: tuple[str, ...]) -> list[int]:
    if not name:
        return []
    return list(range(len(state_names))) if name == "all" else [state_names.index(name)]
