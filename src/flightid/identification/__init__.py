"""flightid.identification: on-line identification of x(k+1) = A x(k) + B u(k) from noisy states.

The minimum-variance identifier of Kotob & Kaufman (:class:`MinimumVariance`) and its peers on one
interface (:class:`RecursiveEstimator`): configured strategies whose ``update`` returns a new
frozen :class:`ParameterEstimate`. :func:`identify` runs one on recorded data. Depends only on
numpy, scipy and numba. Names are imported from their modules on first use
(:mod:`flightid.exports`).
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "base": ("InnovationCovarianceError", "NonFiniteEstimateError", "ParameterEstimate", "RecursiveEstimator",
             "RegressionPair"),
    "structure": ("ParameterStructure",),
    "minimum_variance": ("MinimumVariance", "MinimumVarianceConfig"),
    "least_squares": ("WeightedLeastSquares",),
    "kalman": ("ExtendedKalman",),
    "stochastic_approximation": ("StochasticApproximation",),
    "bias_compensated": ("BiasCompensatedLeastSquares", "BiasCompensationError"),
    "instrumental_variable": ("InstrumentalVariable",),
    "state_filter": ("StateEstimate", "StateFilter"),
    "registry": ("METHODS", "make_estimator"),
    "recorded": ("IdentificationResult", "identify"),
    "batched": ("BatchEstimate", "BatchedEstimator"),
})
