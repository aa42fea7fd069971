"""flightid.control: reference model, discrete LQR and the Alag–Kaufman model-following law.

Paper section 8.1 and SPEC section 8. Depends on numpy, scipy and python-control, and on the
small compiled kernels of :mod:`flightid.compiled`.
"""

from flightid.control.errors import ControlError
from flightid.control.lqr import lqr_gain
from flightid.control.model_following import (
    DEFAULT_INPUT_WEIGHT,
    DEFAULT_STATE_WEIGHT,
    F16_INPUT_LIMITS_RAD,
    ControlCommand,
    ControllerGains,
    ModelFollowingController,
)
from flightid.control.reference import HandlingQualities, Mode, ReferenceModel, classify_lateral_eigenvalues

__all__ = [
    "ControlCommand",
    "ControlError",
    "ControllerGains",
    "DEFAULT_INPUT_WEIGHT",
    "DEFAULT_STATE_WEIGHT",
    "F16_INPUT_LIMITS_RAD",
    "HandlingQualities",
    "Mode",
    "ModelFollowingController",
    "ReferenceModel",
    "classify_lateral_eigenvalues",
    "lqr_gain",
]
