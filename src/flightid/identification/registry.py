"""The estimator registry: every name a method goes by, resolved in one place (:func:`resolve_method`),
and how to build it (:func:`make_estimator`).

A method name is one of

- a built-in method (:data:`METHODS`): ``mv``, ``wls``, ``ekf``, ...;
- a named variant (:data:`VARIANTS`): a built-in with some options set, e.g. ``mv_paper``;
- an installed entry point of group ``flightid.estimators`` (:data:`ESTIMATOR_GROUP`), whose
  object is a :class:`~flightid.identification.base.RecursiveEstimator` subclass;
- ``module:Class``: a :class:`~flightid.identification.base.RecursiveEstimator` subclass in an
  importable module (``Class`` may be dotted, ``Outer.Inner``).

They are tried in that order: a built-in or a variant cannot be shadowed. docs/extending.md has a
worked example of a researcher's own identifier.

Light to import (the command line reads it to build its parser without loading numba or SciPy):
each estimator's module is imported when its class is first asked for.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from flightid.errors import InputError
from flightid.loading import load_object

__all__ = ["ESTIMATOR_GROUP", "METHODS", "VARIANTS", "Method", "UnknownMethodError", "Variant",
           "available_methods", "estimator_class", "estimator_options", "expanded_variant", "expected_methods",
           "make_estimator", "resolve_method"]

#: The built-in methods: name -> (module of flightid.identification, class).
_CLASSES = {
    "mv": ("minimum_variance", "MinimumVariance"),
    "wls": ("least_squares", "WeightedLeastSquares"),
    "ekf": ("kalman", "ExtendedKalman"),
    "sa": ("stochastic_approximation", "StochasticApproximation"),
    "bcls": ("bias_compensated", "BiasCompensatedLeastSquares"),
    "iv": ("instrumental_variable", "InstrumentalVariable"),
    "decoupled": ("decoupled", "Decoupled"),
}
#: Built-in method names.
METHODS = tuple(_CLASSES)
#: The entry-point group an installed package declares its estimators in (docs/extending.md).
ESTIMATOR_GROUP = "flightid.estimators"
#: The random walk of ``mv_rw``: standard deviation per identification as a fraction of each
#: parameter's start value (plus 0.01), MV's time-varying form (eqs. 25-28).
RANDOM_WALK_FRACTION = 1e-2


def _random_walk(*, structure, start_theta) -> dict[str, Any]:
    import numpy as np

    theta = np.asarray(start_theta, dtype=float)
    if theta.shape != structure.mask.shape:
        raise InputError(f"mv_rw: start_theta has shape {theta.shape}; expected {structure.mask.shape}, the "
                         "[A B] of the model the estimate starts from")
    q = np.abs(structure.unknowns(theta))
    return {"process_noise": ((RANDOM_WALK_FRACTION * (q + 0.01)) ** 2).tolist()}


@dataclass(frozen=True)
class Variant:
    """A built-in method with some of its options set.

    Attributes
    ----------
    method : str
        The built-in method (one of :data:`METHODS`).
    options : Mapping
        Its options (options given with the variant's name override them).
    description : str
        What the variant is, one line.
    scaled : callable or None
        ``scaled(structure=, start_theta=)`` -> options that scale with the start model's values
        of the unknowns (``start_theta``: [A B] of the model the estimate starts from), or None.
    scaled_keys : tuple of str
        The options ``scaled`` makes (given explicitly, they are not computed).
    """

    method: str
    options: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    scaled: Callable[..., dict[str, Any]] | None = None
    scaled_keys: tuple[str, ...] = ()


#: The named variants (docs/method.md sections 4, 5 and 7).
VARIANTS: Mapping[str, Variant] = MappingProxyType({
    "mv_paper": Variant("mv", {"closed_loop_correction": False},
                        "MV with the bias correction of eq. (21) as the paper has it, without its closed-loop "
                        "extension"),
    "mv_prior": Variant("mv", {"second_moment": "prior"},
                        "MV with the paper's prior second moment T (eqs. 29, 30) instead of the conditional one"),
    "mv_nobr": Variant("mv", {"bias_reduction": False}, "MV without bias reduction"),
    "mv_rw": Variant("mv", {}, "MV with a random walk (eqs. 25-28): each parameter's standard deviation per "
                     f"identification {RANDOM_WALK_FRACTION:g} x (|its start value| + 0.01)",
                     scaled=_random_walk, scaled_keys=("process_noise",)),
    "ekf_fixed": Variant("ekf", {"process_noise_window": 0},
                         "the EKF with its state process noise fixed at the measurement noise's level (not adapted "
                         "to its innovations)"),
    "ekf_oe": Variant("ekf", {"state_process_fraction": 0.01, "process_noise_window": 0},
                      "the EKF with almost no state process noise (1 % of the measurement noise, fixed), close to "
                      "an output-error estimator"),
})

BUILT_IN, VARIANT, ENTRY_POINT, CLASS = "built-in", "variant", "entry point", "module:Class"


class UnknownMethodError(InputError):
    """A method name that is no built-in, variant, installed entry point or ``module:Class``."""


@dataclass(frozen=True, eq=False)
class Method:
    """What a method name stands for (from :func:`resolve_method`).

    Attributes
    ----------
    name : str
        The name as given.
    kind : str
        ``"built-in"``, ``"variant"``, ``"entry point"`` or ``"module:Class"``.
    target : str
        ``module:Class`` of the estimator class.
    base : str or None
        The built-in method of a built-in or a variant (None for a researcher's class).
    variant : Variant or None
        The variant's options, for a variant.
    source : str
        For an entry point, the distribution that declares it.
    """

    name: str
    kind: str
    target: str
    base: str | None = None
    variant: Variant | None = None
    source: str = ""

    @property
    def description(self) -> str:
        """The method in one line (the variant's description, else its class docstring's first line)."""
        if self.variant is not None:
            return self.variant.description
        doc = inspect.getdoc(self.estimator_class()) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

    def estimator_class(self) -> type:
        """The estimator class (imported on first use)."""
        return self._estimator_class

    @functools.cached_property
    def _estimator_class(self) -> type:
        return _load_estimator_class(self.target, self.name)

    def options_for(self, *, structure, start_theta=None, given: Mapping[str, Any] = MappingProxyType({})
                    ) -> dict[str, Any]:
        """The options the name itself sets (a variant's), before the ``given`` ones."""
        variant = self.variant
        if variant is None:
            return {}
        options = dict(variant.options)
        if variant.scaled is not None and not set(variant.scaled_keys) <= set(given):
            if start_theta is None:
                raise InputError(f"method {self.name!r} scales its options ({', '.join(variant.scaled_keys)}) with "
                                 "the start model's values: give start_theta, the [A B] (n, n+m) the estimate "
                                 "starts from, or the options themselves")
            options.update(variant.scaled(structure=structure, start_theta=start_theta))
        return options


def _entry_points(group: str):
    return importlib.metadata.entry_points(group=group)


def _load_estimator_class(target: str, name: str) -> type:
    cls = load_object(target, what=f"method {name!r}", example="mypackage.estimators:MyEstimator")
    from flightid.identification.base import RecursiveEstimator  # (SciPy: imported when a class is checked)

    if not (inspect.isclass(cls) and issubclass(cls, RecursiveEstimator)):
        raise InputError(f"method {name!r}: {target} is {_kind_of(cls)}; expected a subclass of "
                         "flightid.identification.base.RecursiveEstimator")
    return cls


def _kind_of(value) -> str:
    return f"the class {value.__name__}, not a subclass" if inspect.isclass(value) else f"a {type(value).__name__}"


def expected_methods() -> str:
    """What a method name may be, with the names there are (for error messages)."""
    installed = sorted({entry.name for entry in _entry_points(ESTIMATOR_GROUP)} - set(_CLASSES) - set(VARIANTS))
    return (f"a built-in ({', '.join(METHODS)}), a variant ({', '.join(VARIANTS)}), an entry point of group "
            f"{ESTIMATOR_GROUP} ({', '.join(installed) or 'none installed'}) or module:Class")


def resolve_method(name: str) -> Method:
    """What the method ``name`` stands for (module docstring); a ``module:Class`` or an entry point
    is imported and checked to be a :class:`~flightid.identification.base.RecursiveEstimator`.

    Raises
    ------
    UnknownMethodError
        No method goes by that name.
    InputError
        The module or the class is missing, or it is not a RecursiveEstimator.
    """
    if not isinstance(name, str) or not name.strip():
        raise UnknownMethodError(f"Unknown method {name!r}. Expected {expected_methods()}.")
    name = name.strip()
    if name in _CLASSES:
        module, cls = _CLASSES[name]
        return Method(name=name, kind=BUILT_IN, target=f"flightid.identification.{module}:{cls}", base=name)
    if name in VARIANTS:
        variant = VARIANTS[name]
        module, cls = _CLASSES[variant.method]
        return Method(name=name, kind=VARIANT, target=f"flightid.identification.{module}:{cls}",
                      base=variant.method, variant=variant)
    if ":" in name:
        method = Method(name=name, kind=CLASS, target=name)
    else:
        found = _entry_points(ESTIMATOR_GROUP).select(name=name)
        entry = next(iter(found), None)
        if entry is None:
            raise UnknownMethodError(f"Unknown method {name!r}. Expected {expected_methods()}.")
        method = Method(name=name, kind=ENTRY_POINT, target=entry.value.split("[")[0].strip(),
                        source=getattr(entry.dist, "name", "") or "")
    method.estimator_class()
    return method


def available_methods() -> list[Method]:
    """Every method there is by name: the built-ins, the variants, the installed entry points (not
    loaded: a broken one is listed, and fails when its class is asked for)."""
    methods = [resolve_method(name) for name in (*METHODS, *VARIANTS)]
    seen = {method.name for method in methods}
    for entry in sorted(_entry_points(ESTIMATOR_GROUP), key=lambda e: e.name):
        if entry.name not in seen:
            seen.add(entry.name)
            methods.append(Method(name=entry.name, kind=ENTRY_POINT, target=entry.value.split("[")[0].strip(),
                                  source=getattr(entry.dist, "name", "") or ""))
    return methods


def estimator_class(method: str) -> type:
    """The estimator class of a method name (any form, :func:`resolve_method`)."""
    return resolve_method(method).estimator_class()


def expanded_variant(method: str) -> tuple[str, dict[str, Any]]:
    """``(built-in method, options)`` of a variant whose options are fixed (``mv_paper`` -> ``("mv",
    {"closed_loop_correction": False})``); any other name ``(name, {})``. What a campaign's rows
    record as their estimator and options."""
    variant = VARIANTS.get(method)
    if variant is None or variant.scaled is not None:
        return method, {}
    return variant.method, dict(variant.options)


def estimator_options(cls: type) -> dict[str, Any] | None:
    """The options an estimator class takes, ``{name: default}`` (``inspect.Parameter.empty`` when
    it has none), without ``structure`` and ``noise_std``; None when it takes any (``**options``)."""
    options = {}
    for name, parameter in inspect.signature(cls).parameters.items():
        if parameter.kind is inspect.Parameter.VAR_KEYWORD:
            return None
        if parameter.kind in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD) \
                and name not in ("structure", "noise_std"):
            options[name] = parameter.default
    return options


def make_estimator(method: str, *, structure, noise_std, start_theta=None, **options):
    """Build the estimator ``method`` (any name :func:`resolve_method` takes) with its keyword ``options``.

    A variant's options come first, the ``options`` given override them. ``start_theta`` ([A B]
    (n, n+m) of the model the estimate starts from) is needed only by variants that scale with it
    (``mv_rw``). ``ell=None`` means the method's default period.

    Raises :class:`~flightid.errors.InputError` for an unknown method or an option the method does not take.
    """
    resolved = resolve_method(method)
    cls = resolved.estimator_class()
    options = {**resolved.options_for(structure=structure, start_theta=start_theta, given=options), **options}
    taken = estimator_options(cls)
    unknown = [] if taken is None else sorted(set(options) - set(taken))
    if unknown:
        raise InputError(f"Method {method!r} takes no option {', '.join(map(repr, unknown))}; its options: "
                         f"{', '.join(sorted(taken))}.")
    try:
        return cls(structure=structure, noise_std=noise_std, **options)
    except (TypeError, ValueError) as error:     # a value of the wrong kind, e.g. a word for a number
        raise InputError(f"Method {method!r}: an option has a value of the wrong kind ({error}); options "
                         f"given: {options}.") from None
