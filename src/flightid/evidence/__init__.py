"""flightid.evidence: measuring. What a run is judged by, and the evidence at scale.

:func:`evaluate` scores a run's identification against the trim and reachable models and the
bound; :func:`predict` scores its models on the validation set of the aircraft as it is;
:func:`fly_once` flies a scenario into a run folder with both. Campaigns, the studies and the
fault table fly many runs (here, in a process pool or on Dask: :mod:`.parallel`); the bench
measures speed; :mod:`.plots` draws the figures. Names are imported on first use.
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "evaluation": ("Evaluation", "evaluate", "evaluation_of", "scored_summary"),
    "predictions": ("Prediction", "predict"),
    "flights": ("fly_once",),
    "validity": ("reachable_against_trim",),
})
