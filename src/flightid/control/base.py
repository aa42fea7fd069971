"""What a control law is to the closed loop, and the names laws go by (:func:`resolve_law`, :func:`make_law`).

The loop (flightid.testbed.loop) holds one law. Every adaptation period it calls ``adapt`` with the
identifier's latest estimate, every sample ``command`` with the gains adapt returned. A law is any
object with these two methods (:class:`ControlLaw`); :class:`~flightid.control.model_following.
ModelFollowingController` is the built-in one (docs/method.md section 8).

``adapt(*, A_hat, B_hat, previous=None) -> gains``
    A_hat (n, n), B_hat (n, m): the discrete plant estimate; previous: the gains in use (None at
    the start). The gains are any object with

    - ``feedback``: (m, n) array K, or None. The command's dependence on the state estimate,
      u = ... - K x_plant (the model-following law's u_2 = K (x_m - x_p)); the loop uses it for
      the measurement noise the feedback carries into the input, E{u eta^T} = -K Ks R, which MV
      corrects for (docs/closed_loop_bias.md). None: the command does not depend on x_plant (zero).
    - ``kept_previous`` (bool, default False) and ``reason`` (str or None): the law refused the
      estimate and kept ``previous``, and why; the loop counts and reports it.

    :class:`LawGains` holds these. A law that cannot design gains and has no ``previous`` raises
    :class:`~flightid.control.errors.ControlError`.

``command(gains, *, x_plant, x_model, u_model, excitation=None, check_inputs=True) -> command``
    x_plant (n,): the state filter's estimate; x_model (n,): the reference model's state; u_model
    (m,): the pilot's input to the reference model; excitation (m,) or None: a designed input to
    add at the surfaces; check_inputs False: the loop's own arrays, right by construction. The
    command is any object with ``u`` (m,), rad, the surface command within the surface limits,
    and ``saturated`` (m,) bool, which inputs were clipped (:class:`LawCommand`).

The loop builds a law as ``cls(**context, **options)``: of the context keywords
(:data:`LAW_CONTEXT`) it passes those the class's ``__init__`` names (all of them to
``**kwargs``); ``options`` are the scenario's ``[controller] options``.

A law name (``[controller] law``) is ``model_following`` (the built-in), an installed entry point
of group ``flightid.controllers`` (:data:`CONTROLLER_GROUP`), or ``module:Class``; tried in that
order. docs/extending.md has a worked example.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import inspect
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from flightid.arrays import frozen
from flightid.errors import InputError
from flightid.loading import load_object

__all__ = ["CONTROLLER_GROUP", "DEFAULT_LAW", "LAW_CONTEXT", "CheckedLaw", "ControlLaw", "Law", "LawCommand",
           "LawGains", "available_laws", "make_law", "resolve_law"]

#: The built-in laws: name -> ``module:Class``.
LAWS = {"model_following": "flightid.control.model_following:ModelFollowingController"}
DEFAULT_LAW = "model_following"
#: The entry-point group an installed package declares its control laws in (docs/extending.md).
CONTROLLER_GROUP = "flightid.controllers"
#: What the loop offers a law's constructor: keyword -> what it is.
LAW_CONTEXT = {
    "reference": "the reference model to follow (flightid.control.reference.ReferenceModel: A, B, dt)",
    "input_limits_rad": "(m,) symmetric surface limits, rad",
    "A_start": "(n, n) discrete A of the start model (the trim model unless [estimator] start names a file)",
    "B_start": "(n, m) discrete B of the start model",
    "dt": "the sample time, s",
    "effectiveness_signs": "(n, m) known signs of B (-1, 0, +1) with [monitor] reversal_guard, else None",
}
BUILT_IN, ENTRY_POINT, CLASS = "built-in", "entry point", "module:Class"


@runtime_checkable
class ControlLaw(Protocol):
    """A control law the loop adapts and applies (module docstring)."""

    def adapt(self, *, A_hat, B_hat, previous=None) -> Any:
        """Gains for the plant estimate (A_hat, B_hat), or ``previous`` kept (module docstring)."""

    def command(self, gains, *, x_plant, x_model, u_model, excitation=None, check_inputs=True) -> Any:
        """The surface command of one sample (module docstring)."""


@dataclasses.dataclass(frozen=True, eq=False)
class LawGains:
    """Gains as the loop reads them (a value).

    Attributes
    ----------
    feedback : ndarray (m, n) or None
        K of u = ... - K x_plant; None: no state feedback.
    kept_previous : bool
        The estimate was refused and these are the earlier gains.
    reason : str or None
        Why it was refused.
    parameters : Mapping
        The law's own gains by name (its feedforward, ...), for its ``command``.
    """

    feedback: np.ndarray | None = None
    kept_previous: bool = False
    reason: str | None = None
    parameters: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.feedback is not None:
            object.__setattr__(self, "feedback", frozen(self.feedback))


@dataclasses.dataclass(frozen=True, eq=False)
class LawCommand:
    """One sample's command (a value): ``u`` (m,) within the surface limits, rad; ``saturated`` (m,),
    which inputs were clipped."""

    u: np.ndarray
    saturated: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "u", frozen(self.u))
        object.__setattr__(self, "saturated", frozen(self.saturated, dtype=bool))

    @classmethod
    def clipped(cls, u, *, input_limits_rad) -> LawCommand:
        """``u`` clipped to +-``input_limits_rad`` (a NaN stays NaN: the run must not hide it)."""
        u = np.asarray(u, dtype=float)
        limits = np.asarray(input_limits_rad, dtype=float)
        clipped = np.clip(u, -limits, limits)
        return cls(u=clipped, saturated=clipped != u)


class CheckedLaw:
    """A researcher's law as the loop reads it: its gains' ``feedback`` made an (m, n) array (zero for
    None), ``kept_previous`` and ``reason`` defaulted, its command checked to be ``u`` (m,) and
    ``saturated`` (m,); a law that returns something else stops the run with one line saying what.

    Parameters
    ----------
    law : ControlLaw
    name : str
        The law's name, for messages.
    n_states, n_inputs : int
    """

    def __init__(self, law, *, name: str, n_states: int, n_inputs: int) -> None:
        self.law, self.name, self.n_states, self.n_inputs = law, name, n_states, n_inputs
        self._no_feedback = frozen(np.zeros((n_inputs, n_states)))

    def adapt(self, *, A_hat, B_hat, previous=None) -> LawGains:
        gains = self.law.adapt(A_hat=A_hat, B_hat=B_hat,
                               previous=None if previous is None else previous.parameters["law_gains"])
        if not hasattr(gains, "feedback"):
            raise InputError(f"control law {self.name!r}: adapt returned a {type(gains).__name__} without "
                             "`feedback`; expected gains with feedback, an (m, n) array or None "
                             "(flightid.control.base.LawGains)")
        feedback = self._no_feedback if gains.feedback is None else np.asarray(gains.feedback, dtype=float)
        if feedback.shape != (self.n_inputs, self.n_states) or not np.all(np.isfinite(feedback)):
            raise InputError(f"control law {self.name!r}: adapt returned feedback of shape {feedback.shape}; "
                             f"expected a finite ({self.n_inputs}, {self.n_states}) array or None")
        return LawGains(feedback=feedback, kept_previous=bool(getattr(gains, "kept_previous", False)),
                        reason=getattr(gains, "reason", None), parameters={"law_gains": gains})

    def command(self, gains: LawGains, *, x_plant, x_model, u_model, excitation=None,
                check_inputs=True) -> LawCommand:
        command = self.law.command(gains.parameters["law_gains"], x_plant=x_plant, x_model=x_model,
                                   u_model=u_model, excitation=excitation, check_inputs=check_inputs)
        if not isinstance(command, LawCommand):
            if not (hasattr(command, "u") and hasattr(command, "saturated")):
                raise InputError(f"control law {self.name!r}: command returned a {type(command).__name__} without "
                                 "u and saturated; expected a command with both (flightid.control.base.LawCommand)")
            command = LawCommand(u=command.u, saturated=command.saturated)
        if command.u.shape != (self.n_inputs,) or command.saturated.shape != (self.n_inputs,):
            raise InputError(f"control law {self.name!r}: command returned u of shape {command.u.shape} and "
                             f"saturated of shape {command.saturated.shape}; expected ({self.n_inputs},) each")
        return command


@dataclasses.dataclass(frozen=True, eq=False)
class Law:
    """What a law name stands for (from :func:`resolve_law`): ``name`` as given, ``kind``
    (``"built-in"``, ``"entry point"`` or ``"module:Class"``), ``target`` (``module:Class``) and,
    for an entry point, the distribution that declares it (``source``)."""

    name: str
    kind: str
    target: str
    source: str = ""

    @functools.cached_property
    def law_class(self) -> type:
        """The law's class (imported on first use), checked to have ``adapt`` and ``command``."""
        cls = load_object(self.target, what=f"control law {self.name!r}", example="mypackage.laws:MyLaw")
        if not (inspect.isclass(cls) and callable(getattr(cls, "adapt", None))
                and callable(getattr(cls, "command", None))):
            raise InputError(f"control law {self.name!r}: {self.target} is not a class with adapt and command "
                             "methods; expected a control law (flightid.control.base.ControlLaw)")
        return cls

    @property
    def description(self) -> str:
        """The first line of the class's docstring."""
        doc = (inspect.getdoc(self.law_class) or "").strip()
        return doc.splitlines()[0] if doc else ""

    @property
    def options(self) -> dict[str, Any] | None:
        """``{option: default}`` the class takes beyond the context (None: any, ``**kwargs``)."""
        options = {}
        for name, parameter in inspect.signature(self.law_class).parameters.items():
            if parameter.kind is inspect.Parameter.VAR_KEYWORD:
                return None
            if parameter.kind is not inspect.Parameter.VAR_POSITIONAL and name not in LAW_CONTEXT:
                options[name] = parameter.default
        return options


def _entry_points():
    return importlib.metadata.entry_points(group=CONTROLLER_GROUP)


def _entry_law(entry) -> Law:
    return Law(name=entry.name, kind=ENTRY_POINT, target=entry.value.split("[")[0].strip(),
               source=getattr(entry.dist, "name", "") or "")


def expected_laws() -> str:
    """What a law name may be, with the names there are (for error messages)."""
    installed = sorted({entry.name for entry in _entry_points()} - set(LAWS))
    return (f"{', '.join(LAWS)}, an entry point of group {CONTROLLER_GROUP} "
            f"({', '.join(installed) or 'none installed'}) or module:Class")


def resolve_law(name: str) -> Law:
    """What the law ``name`` stands for; an entry point or a ``module:Class`` is imported and checked.

    Raises
    ------
    InputError
        No law goes by that name, or its module or class is missing or not a law.
    """
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"unknown control law {name!r}; expected {expected_laws()}")
    name = name.strip()
    if name in LAWS:
        return Law(name=name, kind=BUILT_IN, target=LAWS[name])
    if ":" in name:
        law = Law(name=name, kind=CLASS, target=name)
    else:
        entry = next(iter(_entry_points().select(name=name)), None)
        if entry is None:
            raise InputError(f"unknown control law {name!r}; expected {expected_laws()}")
        law = _entry_law(entry)
    law.law_class  # noqa: B018 - imported and checked now, so that a bad name fails where it is given
    return law


def available_laws() -> list[Law]:
    """The built-in law and the installed entry points (not loaded)."""
    laws = [resolve_law(name) for name in LAWS]
    for entry in sorted(_entry_points(), key=lambda e: e.name):
        if entry.name not in {law.name for law in laws}:
            laws.append(_entry_law(entry))
    return laws


def make_law(name: str, *, context: Mapping[str, Any], options: Mapping[str, Any]) -> ControlLaw:
    """Build the law ``name`` from the loop's ``context`` (:data:`LAW_CONTEXT`) and its ``options``.

    The built-in law is returned as it is; any other wrapped in :class:`CheckedLaw`. Raises
    :class:`InputError` for an unknown law, an option it does not take or one the loop gives.
    """
    law = resolve_law(name)
    cls = law.law_class
    given = sorted(set(options) & set(LAW_CONTEXT))
    if given:
        raise InputError(f"controller.options: {', '.join(given)} is given by the loop, not an option; "
                         f"expected options of {name!r}: {', '.join(law.options or ()) or 'none'}")
    taken = law.options
    unknown = [] if taken is None else sorted(set(options) - set(taken))
    if unknown:
        raise InputError(f"controller.options: law {name!r} takes no option {', '.join(map(repr, unknown))}; its "
                         f"options: {', '.join(taken) or 'none'}")
    parameters = inspect.signature(cls).parameters
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    offered = {key: value for key, value in context.items() if takes_any or key in parameters}
    try:
        built = cls(**offered, **options)
    except (TypeError, ValueError) as error:     # a value of the wrong kind, e.g. a word for a number
        raise InputError(f"control law {name!r}: an option has a value of the wrong kind ({error}); options "
                         f"given: {dict(options)}") from None
    if law.kind == BUILT_IN:
        return built
    reference = context["reference"]
    return CheckedLaw(built, name=name, n_states=reference.n_states, n_inputs=reference.n_inputs)
