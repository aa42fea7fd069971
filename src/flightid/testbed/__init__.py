"""flightid.testbed: the closed loop, its plants, scenarios, run folders and the evidence at scale.

:class:`Scenario` says what one run flies; :func:`run_scenario` flies it and returns a
:class:`RunResult`; :func:`evaluate` scores it against the reachable model and the bound;
:func:`fly_once` does the three into a run folder. Names are imported from their modules on
first use (:mod:`flightid.exports`), so the command line stays light.
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "scenario": ("Scenario",),
    "loop": ("ClosedLoop", "run_scenario"),
    "records": ("RunResult", "SampleRecord"),
    "evaluation": ("Evaluation", "evaluate"),
    "flights": ("fly_once",),
    "validity": ("reachable_against_trim",),
})
