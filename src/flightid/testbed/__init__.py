"""flightid.testbed: flying. Scenarios, plants, faults and monitors, the closed loop, run folders
and telemetry.

:class:`Scenario` says what one run flies; :func:`run_scenario` flies it and returns a
:class:`RunResult`. What a run is judged by lives in :mod:`flightid.evidence`, which imports
this package and never the reverse. Names are imported from their modules on first use
(:mod:`flightid.exports`), so the command line stays light.
"""

from flightid.exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "scenario": ("Scenario",),
    "loop": ("ClosedLoop", "run_scenario"),
    "records": ("RunResult", "SampleRecord"),
})
