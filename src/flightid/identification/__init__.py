"""flightid.identification: on-line identification of x(k+1) = A x(k) + B u(k) from noisy states.

The minimum-variance identifier of Kotob & Kaufman (:class:`MinimumVariance`) and its peers on one
interface (:class:`RecursiveEstimator`): configured strategies whose ``update`` returns a new
frozen :class:`ParameterEstimate`. :func:`identify` runs one on recorded data. Depends only on
numpy and scipy.
"""

from flightid.identification.base import (
    InnovationCovarianceError,
    NonFiniteEstimateError,
    ParameterEstimate,
    RecursiveEstimator,
)
from flightid.identification.structure import ParameterStructure
from flightid.identification.minimum_variance import MinimumVariance
from flightid.identification.least_squares import WeightedLeastSquares
from flightid.identification.kalman import ExtendedKalman
from flightid.identification.stochastic_approximation import StochasticApproximation
from flightid.identification.bias_compensated import BiasCompensatedLeastSquares, BiasCompensationError
from flightid.identification.instrumental_variable import InstrumentalVariable
from flightid.identification.state_filter import StateEstimate, StateFilter

__all__ = [
    "ParameterStructure",
    "ParameterEstimate",
    "RecursiveEstimator",
    "InnovationCovarianceError",
    "NonFiniteEstimateError",
    "MinimumVariance",
    "WeightedLeastSquares",
    "ExtendedKalman",
    "StochasticApproximation",
    "BiasCompensatedLeastSquares",
    "BiasCompensationError",
    "InstrumentalVariable",
    "StateFilter",
    "StateEstimate",
]

from flightid.identification.identify import METHODS, IdentificationResult, identify, make_estimator  # noqa: E402

__all__ += ["METHODS", "IdentificationResult", "identify", "make_estimator"]

from flightid.identification.batched import BatchedEstimator, BatchEstimate  # noqa: E402

__all__ += ["BatchedEstimator", "BatchEstimate"]
