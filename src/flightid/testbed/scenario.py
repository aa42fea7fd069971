"""Scenarios: everything one closed-loop run needs, read from and written to TOML.

A scenario file has one table per part; every key is optional and defaults to the paper's FC2
experiment (section 8.2). Each key, its default and what it is (the [faults] keys: flightid.testbed.faults;
docs/configuration.md is made from both and the classes: ``python -m flightid.testbed.configuration``)::

    [flight]                  # what flies, where, for how long
    plant = "jsbsim"          # jsbsim: the nonlinear F-16; linear: its truth model (the linearisation) itself
    duration_s = 60.0         # simulated time
    seed = 0                  # the measurement noise's seed (and the random faults')
    aircraft = "f16"          # the JSBSim aircraft: a model of the jsbsim wheel (docs/aircraft.md)
    airframe = "bare"         # bare: the surfaces follow the commands; augmented: with its stability loops
    axis = "lateral"          # lateral: p, r, beta, phi from aileron, rudder; longitudinal: V, alpha, q,
                              # theta from the elevator (the keys below marked "by axis" follow it)
    # mach = 0.9              # trim Mach number; unset: the aircraft's own (FC2's 0.9 for the f16)
    # altitude_m = 3000.0     # trim altitude above sea level; unset: the aircraft's own (FC2's for the f16)
    heading_deg = 0.0         # true heading at trim
    latitude_deg = 34.9054    # where the flight starts: Edwards AFB
    longitude_deg = -117.8839 # where the flight starts: Edwards AFB

    [timing]                  # the loop's clocks
    dt_s = 0.2                # sampling, state estimate and control
    identification_every = 2  # ell: one identification every 0.4 s
    adaptation_period_s = 1.0 # controller gains from the latest estimates
    adaptation_start_s = 0.0  # the start model's gains until then (by axis: longitudinal 5.0)

    [estimator]               # the identifier, what it identifies and where it starts
    method = "ekf"            # ekf, mv, wls, sa, bcls, iv, decoupled, a variant, an entry point or module:Class
    rows = ["p", "beta"]      # the states whose rows of [A B] are identified; the others are the start model's
                              # (by axis: longitudinal ["alpha", "q"])
    start = "trim"            # the model the estimates start from: "trim" or a truth-model JSON file
    initial_fraction = 0.5    # every unknown starts at 50 % of its start-model value
    prior_relative_std = 0.0  # 0: an uninformed start; else each unknown's prior standard deviation as a
                              # fraction of its start value (at least of a tenth of its row's largest)
    input = "deflection"      # the surfaces' position sensors (mean over each sample), or "command"
    options = {}              # keyword options of the method, e.g. {bias_reduction = true}

    [controller]              # the control law the loop adapts to the estimates
    law = "model_following"   # the Alag-Kaufman law, an entry point or module:Class (docs/extending.md)
    options = {}              # keyword options of the law, e.g. {condition_limit = 1e6}

    [noise]                   # the sensors' measurement noise, white and Gaussian
    std = [2.0, 1.0, 0.5, 1.0]  # one standard deviation of p, r, beta, phi [deg/s, deg/s, deg, deg]
                              # (by axis: longitudinal [0.3, 0.2, 0.5, 0.3] of V, alpha, q, theta
                              # [m/s, deg, deg/s, deg])
    scale = 1.0               # multiplies std (0: noise-free)

    [pilot]                   # the pilot's square waves into the reference model (the paper's inputs)
    aileron_amplitude_deg = 5.0 # the aileron square wave's amplitude
    frequency_hz = 0.4        # the square waves' frequency
    rudder_amplitude_deg = 0.0  # the rudder square wave's amplitude (the paper excites the aileron only)
    # elevator_amplitude_deg = 0.5  # a longitudinal flight's elevator square wave (unset: 0.5)

    [excitation]              # designed input for identification (flightid.identification.excitation)
    kind = "multisine"        # none (the paper's inputs only), multisine, doublet, 3211
    enters = "reference"      # reference: through the reference model's input; surface: added to the command
    amplitude_deg = [3.0, 15.0]  # peaks, aileron and rudder (by axis: longitudinal, unset: the elevator's
                              # peak that pulls about 1 g in a steady pull-up, from the aircraft's model)
    band_hz = [0.1, 1.2]      # multisine harmonics within this band
    period_s = 20.0           # the multisine's window (its base frequency is 1 / period_s)
    start_s = 0.0             # the excitation starts then
    end_s = inf               # and stops then
    until_identified = false  # stop once every sensitive parameter's bound is below target_relative_std
    target_relative_std = 0.1 # the bound, as a fraction of the parameter, that until_identified waits for

    [reference_model]         # the model the aircraft is made to follow (flightid.control.reference)
    design = "coordinated"    # coordinated: LQR with sideslip penalised; sampled, continuous: poles on the targets
    # roll_time_constant_s = 0.4    # roll-mode target of the sampled and continuous designs (unset: 0.4)
    # dutch_roll_damping = 0.6      # Dutch-roll damping target of those designs (unset: 0.6)
    # spiral_time_constant_s = 5.0  # spiral-mode target of those designs (unset: 5.0)

    [faults]                  # sensor, actuator and air faults; none by default (flightid.testbed.faults)

    [monitor]                 # the loop's watch on its measurements and its identifier
    gate_probability = 1e-6   # chi-square gate on the state filter's innovation; 0 = off
    gate_after_s = 5.0        # no gate while the first estimates are still far off
    divergence_nis_factor = 5.0 # divergence: the identifier's mean NIS above this times its expected value
    reversal_guard = false    # adaptation refuses an estimate that reverses a surface's main effect

    [telemetry]               # MAVLink 2 to a ground station, and a .tlog record
    mavlink = ""              # pymavlink URL, "" = off
    tlog = ""                 # a .tlog file to record every message to, "" = none
    realtime = 0.0            # pace simulated time to the wall clock: 1 = real time, 0 = as fast as possible
    system_id = 1             # MAVLink system id, 1 to 255
    component_id = 1          # MAVLink component id, 1 to 255
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from flightid.aircraft.catalogue import condition_for
from flightid.aircraft.condition import EDWARDS_AFB_LATITUDE_DEG, EDWARDS_AFB_LONGITUDE_DEG, FlightCondition
from flightid.axes import AXES, Axis, axis_named
from flightid.control.base import DEFAULT_LAW, resolve_law
from flightid.errors import InputError
from flightid.files import read_text, write_text_atomic
from flightid.identification.excitation import KINDS as DESIGNED_INPUTS
from flightid.identification.registry import resolve_method
from flightid.testbed.faults import Faults
from flightid.testbed.tables import section_from_table
from flightid.testbed.telemetry_settings import Telemetry

PLANTS = ("jsbsim", "linear")
#: Measurement noise, 1 sigma, of p, r [deg/s], beta, phi [deg] (docs/method.md section 10).
DEFAULT_NOISE_STD_DEG = AXES["lateral"].noise_std


@dataclass(frozen=True)
class Flight:
    plant: str = "jsbsim"
    duration_s: float = 60.0
    seed: int = 0
    aircraft: str = "f16"
    airframe: str = "bare"
    axis: str = "lateral"
    mach: float | None = None
    altitude_m: float | None = None
    heading_deg: float = 0.0
    latitude_deg: float = EDWARDS_AFB_LATITUDE_DEG
    longitude_deg: float = EDWARDS_AFB_LONGITUDE_DEG

    def check(self, where: str) -> None:
        if self.plant not in PLANTS:
            raise InputError(f"{where}: flight.plant = {self.plant!r}; expected one of: {', '.join(PLANTS)}")
        _positive(self.duration_s, f"{where}: flight.duration_s")
        if self.seed < 0:
            raise InputError(f"{where}: flight.seed = {self.seed}; expected an integer >= 0")
        if self.axis not in AXES:
            raise InputError(f"{where}: flight.axis = {self.axis!r}; expected one of: {', '.join(AXES)}")

    @property
    def condition(self) -> FlightCondition:
        return condition_for(self.aircraft, mach=self.mach, altitude_m=self.altitude_m, heading_deg=self.heading_deg,
                             latitude_deg=self.latitude_deg, longitude_deg=self.longitude_deg)


@dataclass(frozen=True)
class Timing:
    dt_s: float = 0.2
    identification_every: int = 2
    adaptation_period_s: float = 1.0
    adaptation_start_s: float | None = None

    def check(self, where: str) -> None:
        if self.adaptation_start_s is not None and not (math.isfinite(self.adaptation_start_s)
                                                        and self.adaptation_start_s >= 0):
            raise InputError(f"{where}: timing.adaptation_start_s = {self.adaptation_start_s}; expected a number "
                             ">= 0 (s)")
        _positive(self.dt_s, f"{where}: timing.dt_s")
        _positive(self.adaptation_period_s, f"{where}: timing.adaptation_period_s")
        if self.identification_every < 1:
            raise InputError(f"{where}: timing.identification_every = {self.identification_every}; "
                             "expected an integer >= 1")

    @property
    def adaptation_every(self) -> int:
        """Samples between controller adaptations (1 s at T = 0.2 s is 5)."""
        return max(1, int(round(self.adaptation_period_s / self.dt_s)))


#: What the identifier is given as each sample's input: the surface position sensors' mean
#: deflection over the sample (after the actuators: the F-16's rudder is rate limited), or the
#: command the controller sent.
INPUT_FORMS = ("deflection", "command")


@dataclass(frozen=True)
class Estimator:
    """The identifier, what it identifies and where it starts.

    The unknowns are the ``rows`` of [A B] (the paper: p and beta); the other rows are the start
    model's. Every unknown starts at ``initial_fraction`` times its value in the ``start`` model
    (the paper: 50 % of the truth). With ``prior_relative_std`` 0 the start is uninformed (each
    method's default covariance, about 100 % of the value); above 0 it is a prior, a stated
    standard deviation of that fraction of each value (at least of a tenth of its row's largest
    value, so that near-zero entries are not pinned): a flight-test engineer's start from the
    wind-tunnel model.
    """

    method: str = "ekf"
    rows: tuple[str, ...] | None = None
    start: str = "trim"
    initial_fraction: float = 0.5
    prior_relative_std: float = 0.0
    input: str = "deflection"
    options: dict = field(default_factory=dict)

    def check(self, where: str) -> None:
        try:
            resolve_method(self.method)
        except InputError as error:
            raise InputError(f"{where}: estimator.method = {self.method!r}: {error}") from None
        if self.input not in INPUT_FORMS:
            raise InputError(f"{where}: estimator.input = {self.input!r}; expected one of: {', '.join(INPUT_FORMS)}")
        if not math.isfinite(self.initial_fraction):
            raise InputError(f"{where}: estimator.initial_fraction must be a finite number")
        if not (math.isfinite(self.prior_relative_std) and self.prior_relative_std >= 0):
            raise InputError(f"{where}: estimator.prior_relative_std = {self.prior_relative_std}; expected a "
                             "number >= 0 (0: an uninformed start)")
        if self.rows is not None and (not self.rows or len(set(self.rows)) != len(self.rows)):
            raise InputError(f"{where}: estimator.rows = {list(self.rows)}; expected the names of one or more "
                             "different states")
        if not self.start:
            raise InputError(f"{where}: estimator.start is empty; expected \"trim\" or a truth-model JSON file")


@dataclass(frozen=True)
class Controller:
    """The control law the loop adapts to the estimates: ``law`` the built-in model-following law,
    an installed entry point of group ``flightid.controllers`` or ``module:Class``
    (flightid.control.base); ``options`` its keyword options."""

    law: str = DEFAULT_LAW
    options: dict = field(default_factory=dict)

    def check(self, where: str) -> None:
        try:
            resolve_law(self.law)
        except InputError as error:
            raise InputError(f"{where}: controller.law = {self.law!r}: {error}") from None


@dataclass(frozen=True)
class Noise:
    std: tuple[float, ...] | None = None
    scale: float = 1.0

    def check(self, where: str) -> None:
        if self.std is not None and (len(self.std) != 4 or any(not (math.isfinite(s) and s >= 0) for s in self.std)):
            raise InputError(f"{where}: noise.std = {list(self.std)}; expected 4 numbers >= 0, one per state "
                             "(p, r deg/s; beta, phi deg on the lateral axis)")
        if not (math.isfinite(self.scale) and self.scale >= 0):
            raise InputError(f"{where}: noise.scale = {self.scale}; expected a number >= 0")


@dataclass(frozen=True)
class Pilot:
    aileron_amplitude_deg: float = 5.0
    frequency_hz: float = 0.4
    rudder_amplitude_deg: float = 0.0
    elevator_amplitude_deg: float | None = None

    def amplitudes(self, axis: Axis) -> tuple[float, ...]:
        """The square waves' amplitudes on ``axis``'s surfaces, deg (the elevator's unset: the axis's)."""
        if axis.name == "lateral":
            return (self.aileron_amplitude_deg, self.rudder_amplitude_deg)
        return (axis.pilot_amplitudes[0] if self.elevator_amplitude_deg is None else self.elevator_amplitude_deg,)

    def check(self, where: str) -> None:
        _positive(self.frequency_hz, f"{where}: pilot.frequency_hz")


EXCITATION_KINDS = DESIGNED_INPUTS
EXCITATION_ENTRIES = ("reference", "surface")


@dataclass(frozen=True)
class Excitation:
    """A designed input that makes the flight informative (docs/method.md section 11)."""

    kind: str = "multisine"
    enters: str = "reference"
    amplitude_deg: tuple[float, ...] | None = None
    band_hz: tuple[float, ...] = (0.1, 1.2)
    period_s: float = 20.0
    start_s: float = 0.0
    end_s: float = math.inf
    until_identified: bool = False
    target_relative_std: float = 0.1

    def check(self, where: str) -> None:
        if self.kind not in EXCITATION_KINDS:
            raise InputError(f"{where}: excitation.kind = {self.kind!r}; expected one of: "
                             f"{', '.join(EXCITATION_KINDS)}")
        if self.enters not in EXCITATION_ENTRIES:
            raise InputError(f"{where}: excitation.enters = {self.enters!r}; expected one of: "
                             f"{', '.join(EXCITATION_ENTRIES)}")
        if self.amplitude_deg is not None and any(not (math.isfinite(a) and a >= 0) for a in self.amplitude_deg):
            raise InputError(f"{where}: excitation.amplitude_deg = {list(self.amplitude_deg)}; expected numbers "
                             ">= 0, deg")
        low, high = (self.band_hz + (math.nan, math.nan))[:2]
        if len(self.band_hz) != 2 or not 0 < low < high:
            raise InputError(f"{where}: excitation.band_hz = {list(self.band_hz)}; expected [low, high] with "
                             "0 < low < high (Hz)")
        _positive(self.period_s, f"{where}: excitation.period_s")
        if not (math.isfinite(self.start_s) and self.start_s >= 0 and self.end_s > self.start_s):
            raise InputError(f"{where}: excitation window {self.start_s} to {self.end_s} s; expected "
                             "0 <= start_s < end_s")
        if not 0 < self.target_relative_std < 1:
            raise InputError(f"{where}: excitation.target_relative_std = {self.target_relative_std}; "
                             "expected a fraction between 0 and 1")


REFERENCE_DESIGNS = ("coordinated", "sampled", "continuous")
#: Designs that place poles on the mode targets (the coordinated one places none).
PLACED_DESIGNS = ("sampled", "continuous")


@dataclass(frozen=True)
class ReferenceModelTargets:
    """The reference model's design; the mode targets apply to the placed designs only (None: the
    :class:`~flightid.control.reference.HandlingQualities` defaults)."""

    design: str = "coordinated"
    roll_time_constant_s: float | None = None
    dutch_roll_damping: float | None = None
    spiral_time_constant_s: float | None = None

    @property
    def targets(self) -> dict[str, float]:
        """The targets given (the ones left None take their defaults)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "design" and v is not None}

    def check(self, where: str) -> None:
        if self.design not in REFERENCE_DESIGNS:
            raise InputError(f"{where}: reference_model.design = {self.design!r}; expected one of: "
                             f"{', '.join(REFERENCE_DESIGNS)}")
        if self.targets and self.design not in PLACED_DESIGNS:
            raise InputError(f"{where}: reference_model.{next(iter(self.targets))} is a pole target, which the "
                             f"{self.design!r} design does not use; expected it only with design = "
                             f"{' or '.join(map(repr, PLACED_DESIGNS))}")
        for key, value in self.targets.items():
            _positive(value, f"{where}: reference_model.{key}")


@dataclass(frozen=True)
class Monitor:
    """Detection: the innovation gate of the state filter and the estimator's divergence monitor;
    ``reversal_guard``: adaptation refuses an estimate that reverses a surface's main effect
    (off by default: the paper's loop has none, and the trade-off is measured in the README)."""

    gate_probability: float = 1e-6
    gate_after_s: float = 5.0
    divergence_nis_factor: float = 5.0
    reversal_guard: bool = False

    def check(self, where: str) -> None:
        if not 0.0 <= self.gate_probability < 1.0:
            raise InputError(f"{where}: monitor.gate_probability = {self.gate_probability}; "
                             "expected 0 (no gate) to < 1")
        if not self.gate_after_s >= 0:
            raise InputError(f"{where}: monitor.gate_after_s = {self.gate_after_s}; expected >= 0")
        _positive(self.divergence_nis_factor, f"{where}: monitor.divergence_nis_factor")


_SECTIONS = {
    "flight": Flight,
    "timing": Timing,
    "estimator": Estimator,
    "controller": Controller,
    "noise": Noise,
    "pilot": Pilot,
    "excitation": Excitation,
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
    controller: Controller = Controller()
    noise: Noise = Noise()
    pilot: Pilot = Pilot()
    excitation: Excitation = Excitation()
    reference_model: ReferenceModelTargets = ReferenceModelTargets()
    telemetry: Telemetry = Telemetry()
    faults: Faults = Faults()
    monitor: Monitor = Monitor()

    def __post_init__(self) -> None:
        self.check("scenario")
        axis = self.axis
        for name, key, default in _axis_defaults(axis):
            section = getattr(self, name)
            if getattr(section, key) is None:
                object.__setattr__(self, name, dataclasses.replace(section, **{key: default}))
        self.faults.check_axis("scenario", state_names=axis.states, input_names=axis.inputs)
        for name, key, values in (("noise", "std", self.noise.std), ("excitation", "amplitude_deg",
                                                                     self.excitation.amplitude_deg)):
            wanted = axis.states if name == "noise" else axis.inputs
            if values is not None and len(values) != len(wanted):
                raise InputError(f"scenario: {name}.{key} = {list(values)}; expected {len(wanted)} numbers, one per "
                                 f"{'state' if name == 'noise' else 'surface'} of the {axis.name} axis "
                                 f"({', '.join(wanted)})")
    @property
    def axis(self) -> Axis:
        """The :class:`~flightid.axes.Axis` the flight is on."""
        return axis_named(self.flight.axis)

    @property
    def noise_std_si(self) -> list[float]:
        """Noise standard deviations in SI units (rad/s, rad, m/s), scale applied."""
        return [s * factor * self.noise.scale for s, factor in zip(self.noise.std, self.axis.state_to_si, strict=True)]

    @property
    def noise_model_std_si(self) -> list[float]:
        """:attr:`noise_std_si` as the filters and bounds assume it: at least 1e-6 (rad/s, rad), since
        they need a positive noise level even for a noise-free run (at 1e-9 their covariances, then
        1e14 times smaller than at the start, lost definiteness in rounding)."""
        return [max(s, 1e-6) for s in self.noise_std_si]

    def check(self, where: str) -> None:
        for name in _SECTIONS:
            getattr(self, name).check(where)

    @property
    def n_samples(self) -> int:
        """The number of samples in the flight, duration over T (the history holds one more, k = 0..N)."""
        return int(round(self.flight.duration_s / self.timing.dt_s))

    def replace(self, **sections: dict) -> Scenario:
        """A copy with some keys changed: ``scenario.replace(flight={"duration_s": 10})``.

        A change of ``flight.axis`` takes the new axis's defaults for the keys that held the old
        one's (rows, noise, excitation peaks) and are not given."""
        sections = {name: dict(values) for name, values in sections.items() if values}
        new_axis = sections.get("flight", {}).get("axis", self.flight.axis)
        if new_axis != self.flight.axis:
            for name, key, default in _axis_defaults(self.axis):
                if key not in sections.get(name, {}) and getattr(getattr(self, name), key) == default:
                    sections.setdefault(name, {})[key] = None
        changed = {name: dataclasses.replace(getattr(self, name), **values) for name, values in sections.items()}
        return dataclasses.replace(self, **changed)

    def to_dict(self) -> dict:
        """The scenario as TOML tables (keys left None, which TOML cannot hold, are left out; the
        [controller] table when it is the default, so that a scenario's TOML and fingerprint are what
        they were before the table existed)."""
        data = {}
        for name in _SECTIONS:
            if name == "controller" and self.controller == Controller():
                continue
            section = getattr(self, name)
            # Scalars, tuples of scalars and option dicts (asdict deep-copies every scalar: slow).
            table = {field.name: getattr(section, field.name) for field in dataclasses.fields(section)}
            data[name] = {k: list(v) if isinstance(v, tuple) else copy.deepcopy(v) if isinstance(v, dict) else v
                          for k, v in table.items() if v is not None}
        return data

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | Path) -> Path:
        """Write the scenario atomically (temporary file, then rename)."""
        return write_text_atomic(path, self.to_toml())

    @classmethod
    def from_dict(cls, data: dict, source: str = "scenario") -> Scenario:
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
    def load(cls, path: str | Path) -> Scenario:
        """Read a scenario file (a run folder's ``config.toml`` is one), checked."""
        path = Path(path)
        text = read_text(path, what="scenario")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise InputError(f"{path}: not valid TOML: {error}") from None
        return cls.from_dict(data, source=str(path))


def _axis_defaults(axis: Axis) -> tuple[tuple[str, str, tuple], ...]:
    """(section, key, default) of the keys a flight's axis decides where they are left unset: its
    identified rows, its sensors' noise, its excitation's peaks and when its adaptation starts
    (:mod:`flightid.axes`)."""
    return (("estimator", "rows", axis.identified_rows), ("noise", "std", axis.noise_std),
            ("excitation", "amplitude_deg", axis.excitation_peaks),
            ("timing", "adaptation_start_s", axis.adaptation_start_s))


def _positive(value: float, where: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{where} = {value}; expected a number > 0")
