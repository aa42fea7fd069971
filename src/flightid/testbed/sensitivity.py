"""The sensitive parameters: those a flight of the aircraft determines.

A relative error says something only of a parameter the data determine. Which ones those are
depends on the aircraft, its condition, the identified rows and the sensors, not on the run:
each case's are found once, from the equation-error information (Cramér–Rao bound) of its
truth model on a fixed-gain flight of the default designed excitation (60 s on the linear
model, with the case's measurement noise). A parameter is sensitive when its relative bound,
bound over |value|, is within :data:`SENSITIVE_FACTOR` of the median one's: a rule that does not
depend on the flight's length, since every bound shrinks alike with more data. At FC2 it gives
the eight the paper's experiment determines (a11, a12, a13, b11, b12, a32, a33, b32, each within
1.4 times the median; the next, b31, 5 times it).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from flightid.identification.information import bound_std, equation_error_information
from flightid.testbed.faults import Faults
from flightid.testbed.fixed_gains import fly_fixed_gains
from flightid.testbed.parts import flown_excitation, identified_structure, truth_for
from flightid.testbed.scenario import Excitation, Scenario

#: A parameter is sensitive when its relative bound is at most this many times the median.
SENSITIVE_FACTOR = 3.0
#: Length of the flight the information is taken from, s.
REFERENCE_FLIGHT_S = 60.0


def determined(relative_bound: np.ndarray, *, factor: float = SENSITIVE_FACTOR) -> np.ndarray:
    """Which parameters a relative bound (bound over |value|) counts as determined: those within
    ``factor`` times the median of the finite ones."""
    relative_bound = np.asarray(relative_bound, float)
    finite = relative_bound[np.isfinite(relative_bound)]
    if not len(finite):
        return np.zeros(relative_bound.shape, bool)
    return relative_bound <= factor * np.median(finite)


def sensitive_parameters(scenario: Scenario) -> tuple[str, ...]:
    """The names of ``scenario``'s sensitive parameters (module docstring), in the structure's order."""
    condition = scenario.flight.condition
    flight = dataclasses.replace(scenario.flight, plant="linear", mach=condition.mach,
                                 altitude_m=condition.altitude_m, seed=0, duration_s=REFERENCE_FLIGHT_S)
    return _sensitive(flight, scenario.timing, tuple(scenario.estimator.rows), scenario.estimator.input,
                      scenario.noise, scenario.pilot, scenario.reference_model)


@functools.lru_cache(maxsize=32)
def _sensitive(flight, timing, rows, input_form, noise, pilot, reference_model) -> tuple[str, ...]:
    base = Scenario()
    scenario = dataclasses.replace(base, flight=flight, timing=timing, noise=noise, pilot=pilot,
                                   reference_model=reference_model, excitation=Excitation(),
                                   estimator=dataclasses.replace(base.estimator, rows=rows, input=input_form))
    truth = truth_for(scenario)
    structure = identified_structure(scenario, truth)
    excitation = scenario.excitation
    flown = fly_fixed_gains(scenario, truth, kind=excitation.kind,
                            amplitude_deg=flown_excitation(scenario, truth).amplitude_deg,
                            period_s=excitation.period_s, band_hz=tuple(excitation.band_hz),
                            duration_s=REFERENCE_FLIGHT_S, aircraft=Faults())
    starts = np.arange(0, len(flown.u), timing.identification_every)
    phi = np.hstack([flown.x[starts], flown.u[starts]])
    noise_var = np.asarray(scenario.noise_model_std_si) ** 2
    information = equation_error_information(structure, phi, starts, noise_var=noise_var, A=truth.A)[-1]
    relative = bound_std(information) / np.abs(structure.unknowns(truth.theta))
    return tuple(name for name, kept in zip(structure.names, determined(relative), strict=True) if kept)
