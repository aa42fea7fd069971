"""The estimator registry: method names and how to build each (:data:`METHODS`, :func:`make_estimator`).

Light to import (the command line lists the methods without loading numba or SciPy): each
estimator's module is imported when it is first built.
"""

from __future__ import annotations

import importlib

from flightid.errors import InputError

__all__ = ["METHODS", "estimator_class", "make_estimator"]

#: Method names accepted by :func:`make_estimator` and :func:`identify`.
METHODS = ("mv", "wls", "ekf", "sa", "bcls", "iv")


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
}


def make_estimator(method: str, *, structure, noise_std, **options):
    """Build the estimator ``method`` (one of :data:`METHODS`) with its keyword ``options``.

    Raises :class:`InputError` for an unknown method or an option the method does not take.
    ``ell=None`` means the method's default period.
    """
    cls = estimator_class(method)
    try:
        return cls(structure=structure, noise_std=noise_std, **options)
    except TypeError as error:
        raise InputError(f"Method {method!r} does not take these options {sorted(options)}: {error}.") from None
