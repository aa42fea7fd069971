"""flightid.control: reference model, discrete LQR and the Alag–Kaufman model-following law.

Paper section 8.1 and docs/method.md section 8. Depends on numpy, scipy and python-control, and on the
small compiled kernels of :mod:`flightid.compiled`. Names are imported from their modules on
first use (:mod:`flightid.exports`).
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "errors": ("ControlError",),
    "lqr": ("lqr_gain",),
    "model_following": ("DEFAULT_STATE_WEIGHT", "ControlCommand", "ControllerGains", "ModelFollowingController"),
    "reference": ("HandlingQualities", "ReferenceModel"),
})
