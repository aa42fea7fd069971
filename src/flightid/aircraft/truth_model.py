"""The truth model: the discrete A, B of one axis that everything is measured against (FC2's lateral
for the paper's experiment).

File format (JSON, ``"format": "flightid-truth-model"``, ``"version": 2``). Top-level keys:

=================  ==========================================================================
``A``, ``B``       discrete state and input matrices (lists of rows), zero-order hold at ``dt``
``A_continuous``   continuous matrices ``dx/dt = Ac x + Bc u`` from JSBSim's linearisation
``B_continuous``
``dt``             sample time, s
``axis``           ``"lateral"`` or ``"longitudinal"`` (files without it: lateral)
``states``         state names, in order: ``["p", "r", "beta", "phi"]`` or ``["V", "alpha", "q", "theta"]``
``inputs``         input names: ``["aileron", "rudder"]`` or ``["elevator"]``
``units``          ``{"states": [...], "inputs": [...]}``: rad/s, rad, m/s; surface deflection in rad
``input_limits_rad`` each surface's travel, rad (version 1 files lack it: read from the aircraft)
``condition``      the flight condition (mach, altitude_m, heading_deg, latitude_deg, ...)
``trim``           the trim point (mach, altitude_m, alpha_rad, throttle, ...)
``aircraft``       JSBSim model name, ``airframe`` its variant (bare / augmented)
``jsbsim_version`` the JSBSim that produced it
=================  ==========================================================================
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import jsbsim
import numpy as np

from flightid.aircraft.condition import FC2, FlightCondition
from flightid.aircraft.finite_difference import finite_difference_axis
from flightid.aircraft.jsbsim_model import aircraft_spec, load_aircraft
from flightid.aircraft.linearize import (
    LATERAL_INPUT_UNITS,
    LATERAL_INPUTS,
    LATERAL_STATE_UNITS,
    LATERAL_STATES,
    linearize_axis,
)
from flightid.aircraft.trim import TrimPoint, trim
from flightid.arrays import frozen
from flightid.axes import Axis, axis_named
from flightid.errors import InputError
from flightid.files import read_text, write_text_atomic
from flightid.modes import Mode, axis_modes
from flightid.sampling import discretize

FORMAT_NAME = "flightid-truth-model"
FORMAT_VERSION = 2
READS_VERSIONS = (1, 2)
DEFAULT_DT_S = 0.2


@dataclass(frozen=True)
class TruthModel:
    """A linear model of one axis with everything needed to interpret it.

    Attributes
    ----------
    A, B : ndarray
        Discrete ``x(k+1) = A x(k) + B u(k)`` (paper eq. 1) at sample time ``dt`` (read-only).
    A_continuous, B_continuous : ndarray
        The continuous model they were discretised from.
    dt : float
        Sample time, s.
    input_limits_rad : tuple of float
        Each surface's travel, rad (from the aircraft file): where the controller clips.
    axis : str
        ``"lateral"`` or ``"longitudinal"`` (:mod:`flightid.axes`).
    state_names, input_names, state_units, input_units : tuple of str
    condition : FlightCondition
    trim : TrimPoint
    aircraft, airframe, jsbsim_version : str
    """

    A: np.ndarray
    B: np.ndarray
    A_continuous: np.ndarray
    B_continuous: np.ndarray
    dt: float
    condition: FlightCondition
    trim: TrimPoint
    input_limits_rad: tuple[float, ...]
    aircraft: str = "f16"
    airframe: str = "bare"
    jsbsim_version: str = ""
    axis: str = "lateral"
    state_names: tuple[str, ...] = LATERAL_STATES
    input_names: tuple[str, ...] = LATERAL_INPUTS
    state_units: tuple[str, ...] = LATERAL_STATE_UNITS
    input_units: tuple[str, ...] = LATERAL_INPUT_UNITS

    def __post_init__(self):
        for name in ("A", "B", "A_continuous", "B_continuous"):
            object.__setattr__(self, name, frozen(getattr(self, name)))
        object.__setattr__(self, "input_limits_rad", tuple(float(v) for v in self.input_limits_rad))

    @property
    def theta(self) -> np.ndarray:
        """``[A B]``, the paper's parameter matrix (n x (n+m))."""
        return np.hstack([self.A, self.B])

    @property
    def axis_spec(self) -> Axis:
        """The :class:`~flightid.axes.Axis` the model is of."""
        return axis_named(self.axis)

    def modes(self) -> dict[str, Mode]:
        """The continuous model's modes by name: roll subsidence, spiral and Dutch roll, or short
        period and phugoid."""
        return axis_modes(self.A_continuous, axis=self.axis)

    def to_statespace(self, continuous: bool = False):
        """The model as a ``control.StateSpace`` (discrete with ``dt`` unless ``continuous``)."""
        import control  # python-control takes about a second to import (matplotlib, scipy.signal)

        if continuous:
            return control.ss(self.A_continuous, self.B_continuous, np.eye(4), np.zeros((4, 2)),
                              states=list(self.state_names), inputs=list(self.input_names))
        return control.ss(self.A, self.B, np.eye(4), np.zeros((4, 2)), self.dt,
                          states=list(self.state_names), inputs=list(self.input_names))

    def with_dt(self, dt: float) -> TruthModel:
        """The same continuous model discretised at another sample time."""
        A, B = discretize(self.A_continuous, self.B_continuous, dt)
        return replace(self, A=A, B=B, dt=float(dt))

    # --- file format -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "A_continuous": self.A_continuous.tolist(),
            "B_continuous": self.B_continuous.tolist(),
            "dt": self.dt,
            "axis": self.axis,
            "states": list(self.state_names),
            "inputs": list(self.input_names),
            "units": {"states": list(self.state_units), "inputs": list(self.input_units)},
            "input_limits_rad": list(self.input_limits_rad),
            "condition": self.condition.to_dict(),
            "trim": self.trim.to_dict(),
            "aircraft": self.aircraft,
            "airframe": self.airframe,
            "jsbsim_version": self.jsbsim_version,
        }

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON (atomically: a temporary file renamed into place)."""
        return write_text_atomic(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_dict(cls, data: dict, source: str = "truth model") -> TruthModel:
        def need(key):
            if key not in data:
                raise InputError(f"{source}: missing key {key!r}")
            return data[key]

        if data.get("format") != FORMAT_NAME:
            raise InputError(f"{source}: key 'format' is {data.get('format')!r}; expected {FORMAT_NAME!r}")
        if data.get("version") not in READS_VERSIONS:
            raise InputError(f"{source}: key 'version' is {data.get('version')!r}; this flightid reads versions "
                             f"{', '.join(map(str, READS_VERSIONS))}")
        def names(key):
            value = need(key)
            if not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
                raise InputError(f"{source}: key {key!r} is {value!r}; expected a list of names")
            return value

        def table(key):
            value = need(key)
            if not isinstance(value, dict):
                raise InputError(f"{source}: key {key!r} is {value!r}; expected a JSON object")
            return value

        states, inputs = names("states"), names("inputs")
        n, m = len(states), len(inputs)

        def matrix(key, shape):
            raw = need(key)
            try:
                value = np.array(raw, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{source}: key {key!r} is not a matrix of numbers") from None
            if value.shape != shape:
                raise InputError(f"{source}: key {key!r} has shape {value.shape}; expected {shape}")
            if not np.all(np.isfinite(value)):
                raise InputError(f"{source}: key {key!r} has non-finite entries")
            return value

        dt = need("dt")
        if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
            raise InputError(f"{source}: key 'dt' is {dt!r}; expected a number > 0 (seconds)")
        units = table("units")
        try:
            condition = FlightCondition.from_dict(table("condition"))
        except (TypeError, InputError) as error:
            raise InputError(f"{source}: key 'condition' is not a flight condition ({error})") from None
        try:
            trim = TrimPoint.from_dict(table("trim"))
        except TypeError as error:
            raise InputError(f"{source}: key 'trim' is not a trim point ({error})") from None
        aircraft = str(need("aircraft"))
        try:
            axis = axis_named(data.get("axis", "lateral")).name
        except InputError as error:
            raise InputError(f"{source}: key 'axis': {error}") from None
        if "input_limits_rad" in data:
            limits = np.array(matrix("input_limits_rad", (m,)))
            if np.any(limits <= 0):
                raise InputError(f"{source}: key 'input_limits_rad' is {limits.tolist()}; expected travels > 0 (rad)")
        else:
            limits = aircraft_spec(aircraft).limits_rad
        return cls(
            A=matrix("A", (n, n)),
            B=matrix("B", (n, m)),
            A_continuous=matrix("A_continuous", (n, n)),
            B_continuous=matrix("B_continuous", (n, m)),
            dt=float(dt),
            condition=condition,
            trim=trim,
            input_limits_rad=tuple(limits),
            aircraft=aircraft,
            airframe=str(need("airframe")),
            jsbsim_version=str(data.get("jsbsim_version", "")),
            axis=axis,
            state_names=tuple(states),
            input_names=tuple(inputs),
            state_units=tuple(units.get("states", ())),
            input_units=tuple(units.get("inputs", ())),
        )

    @classmethod
    def load(cls, path: str | Path) -> TruthModel:
        """Read a model written by :meth:`save` (or ``flightid linearize --json``)."""
        path = Path(path)
        text = read_text(path, what="truth model")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"{path}: line {error.lineno}, column {error.colno}: not valid JSON "
                             f"({error.msg})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a JSON object at the top level")
        return cls.from_dict(data, source=str(path))


@lru_cache(maxsize=32)
def build_truth_model(
    condition: FlightCondition = FC2,
    aircraft: str = "f16",
    airframe: str = "bare",
    dt: float = DEFAULT_DT_S,
    axis: str = "lateral",
) -> TruthModel:
    """Trim the JSBSim aircraft at ``condition``, linearise, keep the ``axis`` block, discretise.

    The one truth-model factory: every command builds its model here. A model is a value (its
    arrays are read-only), so each (condition, aircraft, airframe, dt, axis) is built once per
    process.

    Examples
    --------
    >>> from flightid.aircraft import build_truth_model
    >>> truth = build_truth_model()           # FC2: Mach 0.9 at 3000 m, bare F-16, T = 0.2 s
    >>> truth.A.shape, truth.B.shape
    ((4, 4), (4, 2))
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InputError(f"sample time dt = {dt!r} s; expected a number > 0")
    axis_spec = axis_named(axis)
    spec = aircraft_spec(aircraft, airframe, axis)
    fdm = load_aircraft(aircraft, airframe, axis=axis)
    point = trim(fdm, condition)
    if axis == "longitudinal":
        # JSBSim's linearisation gets the airspeed column wrong here (the bare F-16's dV/dt per
        # m/s: +4.7 1/s, where the flown response and the central differences give -0.04), so the
        # longitudinal model is the central differences and JSBSim's linearisation the check.
        A_continuous, B_continuous = finite_difference_axis(fdm, spec)
    else:
        A_continuous, B_continuous = linearize_axis(fdm, spec, axis_spec)
    A, B = discretize(A_continuous, B_continuous, dt)
    limits = spec.limits_rad
    return TruthModel(
        A=A, B=B, A_continuous=A_continuous, B_continuous=B_continuous, dt=float(dt),
        condition=condition, trim=point, input_limits_rad=limits,
        aircraft=aircraft, airframe=airframe, jsbsim_version=jsbsim.__version__, axis=axis,
        state_names=axis_spec.states, input_names=axis_spec.inputs, state_units=axis_spec.state_units,
        input_units=axis_spec.input_units,
    )

