"""Scenarios: everything one closed-loop run needs, read from and written to TOML.

A scenario file has one table per part; every key is optional and defaults to the paper's FC2
experiment (section 8.2)::

    [flight]
    plant = "jsbsim"          # or "linear" (the FC2 truth model itself)
    duration_s = 60.0
    seed = 0
    aircraft = "f16"
    airframe = "bare"
    mach = 0.9
    altitude_m = 3000.0
    heading_deg = 0.0
    latitude_deg = 34.9054    # Edwards AFB
    longitude_deg = -117.8839

    [timing]
    dt_s = 0.2                # sampling, state estimate and control
    identification_every = 2  # ell: one identification every 0.4 s
    adaptation_period_s = 1.0 # controller gains from the latest estimates

    [estimator]
    method = "mv"             # mv, wls, ekf, sa, bcls, iv
    initial_fraction = 0.5    # every unknown starts at 50 % of its true value
    options = {}              # keyword options of the method, e.g. {bias_reduction = true}

    [noise]
    std = [2.0, 1.0, 0.5, 1.0]  # p, r [deg/s], beta, phi [deg]
    scale = 1.0

    [pilot]
    aileron_amplitude_deg = 5.0
    frequency_hz = 0.4
    rudder_amplitude_deg = 0.0  # the paper excites the aileron only

    [reference_model]
    design = "coordinated"    # LQR with sideslip penalised; "sampled": poles placed on the targets
    roll_time_constant_s = 0.4  # targets of the placed designs (the coordinated one is checked against them)
    dutch_roll_damping = 0.6
    spiral_time_constant_s = 5.0

    [faults]                  # see flightid.testbed.faults; none by default
    outlier_rate = 0.0
    aileron_effectiveness = 1.0
    aileron_loss_time_s = inf

    [monitor]
    gate_probability = 1e-6   # chi-square gate on the state filter's innovation; 0 = off
    gate_after_s = 5.0        # no gate while the first estimates are still far off
    divergence_nis_factor = 5.0

    [telemetry]
    mavlink = ""              # pymavlink URL, "" = off
    tlog = ""
    realtime = 0.0
    system_id = 1
    component_id = 1
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from flightid.aircraft.condition import EDWARDS_AFB_LATITUDE_DEG, EDWARDS_AFB_LONGITUDE_DEG, FlightCondition
from flightid.errors import InputError
from flightid.files import read_text, write_text_atomic
from flightid.testbed.faults import Faults

PLANTS = ("jsbsim", "linear")


@dataclass(frozen=True)
class Flight:
    plant: str = "jsbsim"
    duration_s: float = 60.0
    seed: int = 0
    aircraft: str = "f16"
    airframe: str = "bare"
    mach: float = 0.9
    altitude_m: float = 3000.0
    heading_deg: float = 0.0
    latitude_deg: float = EDWARDS_AFB_LATITUDE_DEG
    longitude_deg: float = EDWARDS_AFB_LONGITUDE_DEG

    def check(self, where: str) -> None:
        if self.plant not in PLANTS:
            raise InputError(f"{where}: flight.plant = {self.plant!r}; expected one of: {', '.join(PLANTS)}")
        _positive(self.duration_s, f"{where}: flight.duration_s")
        if self.seed < 0:
            raise InputError(f"{where}: flight.seed = {self.seed}; expected an integer >= 0")

    @property
    def condition(self) -> FlightCondition:
        return FlightCondition.at(mach=self.mach, altitude_m=self.altitude_m, heading_deg=self.heading_deg,
                                  latitude_deg=self.latitude_deg, longitude_deg=self.longitude_deg)


@dataclass(frozen=True)
class Timing:
    dt_s: float = 0.2
    identification_every: int = 2
    adaptation_period_s: float = 1.0

    def check(self, where: str) -> None:
        _positive(self.dt_s, f"{where}: timing.dt_s")
        _positive(self.adaptation_period_s, f"{where}: timing.adaptation_period_s")
        if self.identification_every < 1:
            raise InputError(f"{where}: timing.identification_every = {self.identification_every}; expected an integer >= 1")

    @property
    def adaptation_every(self) -> int:
        """Samples between controller adaptations (1 s at T = 0.2 s is 5)."""
        return max(1, int(round(self.adaptation_period_s / self.dt_s)))


@dataclass(frozen=True)
class Estimator:
    method: str = "mv"
    initial_fraction: float = 0.5
    options: dict = field(default_factory=dict)

    def check(self, where: str) -> None:
        from flightid.identification import METHODS

        if self.method not in METHODS:
            raise InputError(f"{where}: estimator.method = {self.method!r}; expected one of: {', '.join(METHODS)}")
        if not math.isfinite(self.initial_fraction):
            raise InputError(f"{where}: estimator.initial_fraction must be a finite number")


@dataclass(frozen=True)
class Noise:
    std: tuple[float, ...] = (2.0, 1.0, 0.5, 1.0)
    scale: float = 1.0

    def check(self, where: str) -> None:
        if len(self.std) != 4 or any(not (math.isfinite(s) and s >= 0) for s in self.std):
            raise InputError(f"{where}: noise.std = {list(self.std)}; expected 4 numbers >= 0 (p, r deg/s; beta, phi deg)")
        if not (math.isfinite(self.scale) and self.scale >= 0):
            raise InputError(f"{where}: noise.scale = {self.scale}; expected a number >= 0")

    @property
    def std_si(self) -> "list[float]":
        """Noise standard deviations in rad/s and rad, scale applied."""
        return [math.radians(s) * self.scale for s in self.std]


@dataclass(frozen=True)
class Pilot:
    aileron_amplitude_deg: float = 5.0
    frequency_hz: float = 0.4
    rudder_amplitude_deg: float = 0.0

    def check(self, where: str) -> None:
        _positive(self.frequency_hz, f"{where}: pilot.frequency_hz")


REFERENCE_DESIGNS = ("coordinated", "sampled", "continuous")


@dataclass(frozen=True)
class ReferenceModelTargets:
    design: str = "coordinated"
    roll_time_constant_s: float = 0.4
    dutch_roll_damping: float = 0.6
    spiral_time_constant_s: float = 5.0

    def check(self, where: str) -> None:
        if self.design not in REFERENCE_DESIGNS:
            raise InputError(f"{where}: reference_model.design = {self.design!r}; expected one of: {', '.join(REFERENCE_DESIGNS)}")
        _positive(self.roll_time_constant_s, f"{where}: reference_model.roll_time_constant_s")
        _positive(self.dutch_roll_damping, f"{where}: reference_model.dutch_roll_damping")
        _positive(self.spiral_time_constant_s, f"{where}: reference_model.spiral_time_constant_s")


@dataclass(frozen=True)
class Telemetry:
    mavlink: str = ""
    tlog: str = ""
    realtime: float = 0.0
    system_id: int = 1
    component_id: int = 1

    def check(self, where: str) -> None:
        if not (math.isfinite(self.realtime) and self.realtime >= 0):
            raise InputError(f"{where}: telemetry.realtime = {self.realtime}; expected a number >= 0 (0 = as fast as possible)")
        for key in ("system_id", "component_id"):
            if not 1 <= getattr(self, key) <= 255:
                raise InputError(f"{where}: telemetry.{key} = {getattr(self, key)}; expected 1 to 255")


@dataclass(frozen=True)
class Monitor:
    """Detection: the innovation gate of the state filter and the estimator's divergence monitor."""

    gate_probability: float = 1e-6
    gate_after_s: float = 5.0
    divergence_nis_factor: float = 5.0

    def check(self, where: str) -> None:
        if not 0.0 <= self.gate_probability < 1.0:
            raise InputError(f"{where}: monitor.gate_probability = {self.gate_probability}; expected 0 (no gate) to < 1")
        if not self.gate_after_s >= 0:
            raise InputError(f"{where}: monitor.gate_after_s = {self.gate_after_s}; expected >= 0")
        _positive(self.divergence_nis_factor, f"{where}: monitor.divergence_nis_factor")


_SECTIONS = {
    "flight": Flight,
    "timing": Timing,
    "estimator": Estimator,
    "noise": Noise,
    "pilot": Pilot,
    "reference_model": ReferenceModelTargets,
    "telemetry": Telemetry,
    "faults": Faults,
    "monitor": Monitor,
}


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run. Build from TOML with :meth:`load`, write with :meth:`save`."""

    flight: Flight = Flight()
    timing: Timing = Timing()
    estimator: Estimator = Estimator()
    noise: Noise = Noise()
    pilot: Pilot = Pilot()
    reference_model: ReferenceModelTargets = ReferenceModelTargets()
    telemetry: Telemetry = Telemetry()
    faults: Faults = Faults()
    monitor: Monitor = Monitor()

    def __post_init__(self) -> None:
        self.check("scenario")

    def check(self, where: str) -> None:
        for name in _SECTIONS:
            getattr(self, name).check(where)

    def replace(self, **sections: dict) -> "Scenario":
        """A copy with some keys changed: ``scenario.replace(flight={"duration_s": 10})``."""
        changed = {name: dataclasses.replace(getattr(self, name), **values) for name, values in sections.items() if values}
        return dataclasses.replace(self, **changed)

    def to_dict(self) -> dict:
        data = {}
        for name in _SECTIONS:
            table = dataclasses.asdict(getattr(self, name))
            data[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}
        return data

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | Path) -> Path:
        """Write the scenario atomically (temporary file, then rename)."""
        return write_text_atomic(path, self.to_toml())

    @classmethod
    def from_dict(cls, data: dict, source: str = "scenario") -> "Scenario":
        sections = {}
        for name, table in data.items():
            if name not in _SECTIONS:
                raise InputError(f"{source}: unknown table [{name}]; expected one of: {', '.join(_SECTIONS)}")
            if not isinstance(table, dict):
                raise InputError(f"{source}: [{name}] must be a table")
            sections[name] = section_from_table(_SECTIONS[name], table, f"{source}: {name}")
        scenario = cls.__new__(cls)
        for name, kind in _SECTIONS.items():
            object.__setattr__(scenario, name, sections.get(name, kind()))
        scenario.check(source)
        return scenario

    @classmethod
    def load(cls, path: str | Path) -> "Scenario":
        path = Path(path)
        text = read_text(path, what="scenario")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise InputError(f"{path}: not valid TOML: {error}") from None
        return cls.from_dict(data, source=str(path))


def section_from_table(kind, table: dict, where: str):
    hints = typing.get_type_hints(kind)
    values = {}
    for key, value in table.items():
        if key not in hints:
            names = ", ".join(f.name for f in dataclasses.fields(kind))
            raise InputError(f"{where}.{key}: unknown key; expected one of: {names}")
        values[key] = _coerce(value, hints[key], f"{where}.{key}")
    return kind(**values)


def _coerce(value, hint, where: str):
    origin = typing.get_origin(hint)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} = {value!r}; expected a number")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where} = {value!r}; expected an integer")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise InputError(f"{where} = {value!r}; expected a string")
        return value
    if hint is dict:
        if not isinstance(value, dict):
            raise InputError(f"{where} = {value!r}; expected a table")
        return dict(value)
    if origin is tuple:
        if not isinstance(value, list):
            raise InputError(f"{where} = {value!r}; expected a list of numbers")
        return tuple(_coerce(v, float, where) for v in value)
    raise TypeError(hint)  # pragma: no cover - a field type this reader does not know


def _positive(value: float, where: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{where} = {value}; expected a number > 0")
