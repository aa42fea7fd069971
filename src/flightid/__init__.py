"""flightid: on-line minimum-variance identification and adaptive flight control on JSBSim.

From Python (:mod:`flightid.api`, docs/python.md): :func:`~flightid.api.fly` flies a scenario and
returns a :class:`~flightid.api.Flight`; :func:`~flightid.api.validate` scores a model on fresh
flights; :func:`~flightid.api.linearize` builds the truth model; :func:`~flightid.api.identify`
identifies recorded data. They are imported on first use, so ``import flightid`` stays light (no
numba, SciPy, JSBSim or matplotlib).

Subpackages
-----------
aircraft
    JSBSim F-16 loading, flight conditions, trim, linearisation and the FC2 truth model.
identification
    Recursive parameter estimators (Kotob & Kaufman's minimum variance filter and its peers).
control
    Reference model, discrete LQR and the Alag-Kaufman model-following law.
testbed
    Flying: scenarios, plants, faults and monitors, the closed loop, run folders and telemetry.
evidence
    Measuring: the evaluation of a run, the validation set and what models predict on it,
    campaigns and studies (here or on Dask), the fault table, the bench and the figures.
commands
    The ``flightid`` command line, a thin layer over both.
"""

from flightid.exports import lazy_exports

__version__ = "0.1.0"

__getattr__, _, __all__ = lazy_exports(__name__, {"api": ("Flight", "fly", "identify", "linearize", "validate")})


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
