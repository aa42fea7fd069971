"""The estimator registry: method names and how to build each (:data:`METHODS`, :func:`make_estimator`).

Light to import (the command line lists the methods without loading numba or SciPy): each
estimator's module is imported when it is first built.
"""

from __future__ import annotations

import importlib
import inspect

from flightid.errors import InputError

__all__ = ["METHODS", "estimator_class", "make_estimator"]

#: Method names accepted by :func:`make_estimator` and :func:`identify`.
METHODS = ("mv", "wls", "ekf", "sa", "bcls", "iv", "decoupled")


def estimator_class(method: str) -> type:
    """The estimator class of a method name (one of :data:`METHODS`)."""
    try:
        module, name = _CLASSES[method]
    except (KeyError, TypeError):
        raise InputError(f"Unknown method {method!r}. Expected one of {METHODS}.") from None
    # Imported on demand: numba and SciPy take most of a second to import, and the command line
    # reads this registry to build its parser.
    return getattr(importlib.import_module(f"flightid.identification.{module}"), name)


_CLASSES = {
    "mv": ("minimum_variance", "MinimumVariance"),
    "wls": ("least_squares", "WeightedLeastSquares"),
    "ekf": ("kalman", "ExtendedKalman"),
    "sa": ("stochastic_approximation", "StochasticApproximation"),
    "bcls": ("bias_compensated", "BiasCompensatedLeastSquares"),
    "iv": ("instrumental_variable", "InstrumentalVariable"),
    "decoupled": ("decoupled", "Decoupled"),
}


def make_estimator(method: str, *, structure, noise_std, **options):
    """Build the estimator ``method`` (one of :data:`METHODS`) with its keyword ``options``.

    Raises :class:`InputError` for an unknown method or an option the method does not take.
    ``ell=None`` means the method's default period.
    """
    cls = estimator_class(method)
    taken = {name for name, parameter in inspect.signature(cls).parameters.items()
             if parameter.kind is inspect.Parameter.KEYWORD_ONLY}
    unknown = sorted(set(options) - taken)
    if unknown:
        raise InputError(f"Method {method!r} takes no option {', '.join(map(repr, unknown))}; its options: "
                         f"{', '.join(sorted(taken - {'structure', 'noise_std'}))}.")
    try:
        return cls(structure=structure, noise_std=noise_std, **options)
    except (TypeError, ValueError) as error:     # a value of the wrong kind, e.g. a word for a number
        raise InputError(f"Method {method!r}: an option has a value of the wrong kind ({error}); options "
                         f"given: {options}.") from None
