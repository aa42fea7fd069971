"""What one closed-loop run is made of, built from its scenario: the truth model, the plant, the
noise draw, the structure and the start of the identifier, the reference model, the controller,
the pilot, the faults, the monitor and the excitation (:func:`loop_parts`).

Each part is a strategy with one job; :mod:`flightid.testbed.loop` steps them.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from flightid.aircraft.truth_model import TruthModel, build_truth_model
from flightid.control.base import ControlLaw, make_law
from flightid.control.reference import HandlingQualities, ReferenceModel
from flightid.errors import InputError
from flightid.identification.base import ParameterEstimate, RecursiveEstimator
from flightid.identification.registry import estimator_class, estimator_options, make_estimator
from flightid.identification.state_filter import StateFilter
from flightid.identification.structure import ParameterStructure
from flightid.testbed.experiment import Experiment
from flightid.testbed.faults import FaultInjector
from flightid.testbed.monitor import Monitor
from flightid.testbed.pilot import pilot_inputs
from flightid.testbed.plants import JSBSimPlant, LinearPlant, Plant
from flightid.testbed.scenario import Excitation, Scenario


def truth_for(scenario: Scenario) -> TruthModel:
    """The scenario's truth model, from the one factory (:func:`build_truth_model`)."""
    flight = scenario.flight
    return build_truth_model(condition=flight.condition, aircraft=flight.aircraft, airframe=flight.airframe,
                             dt=scenario.timing.dt_s, axis=flight.axis)


def make_plant(scenario: Scenario, truth: TruthModel) -> Plant:
    if scenario.flight.plant == "linear":
        return LinearPlant(truth=truth)
    faults = scenario.faults
    return JSBSimPlant(truth=truth, turbulence_severity=faults.turbulence_severity,
                       turbulence_wind_20ft_m_s=faults.turbulence_wind_20ft_m_s, seed=scenario.flight.seed)


def measurement_noise(scenario: Scenario, *, n_states: int) -> np.ndarray:
    """The run's measurement noise eta(k) (eq. 2), (samples + 1, n_states), drawn from the scenario's seed.

    Drawn whole before the run, so runs that differ only in the estimator see the same draw.
    """
    n_samples = scenario.n_samples
    rng = np.random.default_rng(scenario.flight.seed)
    return rng.standard_normal((n_samples + 1, n_states)) * np.asarray(scenario.noise_std_si)


@dataclass(frozen=True, eq=False)
class LoopParts:
    """The collaborators of one run, built from its scenario by :func:`loop_parts`."""

    scenario: Scenario
    truth: TruthModel
    plant: Plant
    noise: np.ndarray
    structure: ParameterStructure
    true_parameters: np.ndarray
    identifier: RecursiveEstimator
    initial_estimate: ParameterEstimate
    state_filter: StateFilter
    reference: ReferenceModel
    controller: ControlLaw
    pilot: np.ndarray
    faults: FaultInjector
    monitor: Monitor
    experiment: Experiment


def loop_parts(scenario: Scenario, *, truth: TruthModel | None = None, plant: Plant | None = None,
               noise: np.ndarray | None = None, sensitive: tuple[str, ...] = ()) -> LoopParts:
    """Everything one run of ``scenario`` needs; ``truth``, ``plant`` and ``noise`` may be given
    (a comparison shares one truth model and one noise draw between estimators); ``sensitive``:
    the parameters an ``until_identified`` excitation waits for."""
    truth = truth if truth is not None else truth_for(scenario)
    dt = scenario.timing.dt_s
    n_samples = scenario.n_samples
    n_states = truth.A.shape[0]
    structure = identified_structure(scenario, truth)
    check_memory(scenario, n_samples=n_samples, n_columns=len(history_columns(truth, structure.names)))
    noise_std = np.asarray(scenario.noise_model_std_si)
    true_parameters = structure.unknowns(truth.theta)
    identifier = identifier_for(scenario, truth, structure, noise_std=noise_std)
    reference = reference_model_for(scenario, truth)
    return LoopParts(
        scenario=scenario, truth=truth,
        plant=plant if plant is not None else make_plant(scenario, truth),
        noise=noise if noise is not None else measurement_noise(scenario, n_states=n_states),
        structure=structure, true_parameters=true_parameters, identifier=identifier,
        initial_estimate=initial_estimate(scenario, truth, structure, identifier),
        # The state filter's process noise: the model error of 50 % wrong parameters is large
        # early on; a modest process noise keeps the filter following the measurements.
        state_filter=StateFilter(noise_std=noise_std, process_noise_std=0.5 * noise_std),
        reference=reference,
        controller=controller_for(scenario, truth, reference),
        pilot=pilot_for(scenario, n_samples=n_samples),
        faults=FaultInjector(scenario.faults, n_samples=n_samples, dt=dt,
                             noise_std=np.asarray(scenario.noise_std_si), seed=scenario.flight.seed,
                             state_names=truth.state_names, input_names=truth.input_names),
        monitor=Monitor(scenario.monitor, n_states=n_states, dt=dt, noise_std=noise_std,
                        state_names=truth.state_names, n_inputs=len(truth.input_names)),
        experiment=Experiment(scenario.excitation, n_samples=n_samples, dt=dt, structure=structure,
                              peaks_si=np.radians(flown_excitation(scenario, truth).amplitude_deg),
                              noise_var=noise_std**2, sensitive=sensitive),
    )


#: The load factor (g) a longitudinal excitation's peak is fitted to, where the scenario gives no peak.
EXCITATION_LOAD_FACTOR_G = 1.0
GRAVITY_M_S2 = 9.80665


def flown_excitation(scenario: Scenario, truth: TruthModel) -> Excitation:
    """The scenario's excitation with its peaks: the ``[excitation]`` table's, or, where it gives
    none (a longitudinal flight's default), the elevator peak fitted to the aircraft: the one that,
    held, would pull :data:`EXCITATION_LOAD_FACTOR_G` in a steady pull-up of the truth model's short
    period, ``n = V q / g`` (the pitch rate from the alpha and q rows at rest), at most a third of
    the elevator's travel. So one default asks 0.7 deg of the F-16 at Mach 0.9 and 6 deg of the 737
    at Mach 0.7, each about the same manoeuvre."""
    excitation = scenario.excitation
    if excitation.amplitude_deg is not None:
        return excitation
    short_period = slice(1, 3)                         # alpha, q
    pitch_rate = -np.linalg.solve(truth.A_continuous[short_period, short_period],
                                  truth.B_continuous[short_period, 0])[1]
    peak = EXCITATION_LOAD_FACTOR_G * GRAVITY_M_S2 / (truth.trim.true_airspeed_m_s * abs(pitch_rate))
    return dataclasses.replace(excitation, amplitude_deg=(float(np.degrees(min(peak, truth.input_limits_rad[0] / 3))),))


def identifier_for(scenario: Scenario, truth: TruthModel, structure: ParameterStructure, *,
                   noise_std: np.ndarray) -> RecursiveEstimator:
    """The ``[estimator]`` identifier, any name the registry resolves, with its options; it
    identifies every ``timing.identification_every``-th pair unless its options say otherwise, or
    it filters every sample, or its class takes no ``ell``."""
    method = scenario.estimator.method
    options = dict(scenario.estimator.options)
    ell = identification_period(scenario)
    if "ell" not in options and ell is not None:
        options["ell"] = ell
    return make_estimator(method, structure=structure, noise_std=noise_std,
                          start_theta=start_model(scenario, truth), **options)


def identification_period(scenario: Scenario, *, method: str | None = None, options: dict | None = None) -> int | None:
    """The ell a run gives ``method`` (default the scenario's, with its options): its ``ell`` option,
    else every sample for a method that filters every sample, else ``timing.identification_every``;
    None for a class that takes no ``ell``."""
    if method is None:
        method, options = scenario.estimator.method, scenario.estimator.options
    options = options or {}
    if "ell" in options:
        return int(options["ell"])
    cls = estimator_class(method)
    taken = estimator_options(cls)
    if taken is not None and "ell" not in taken:
        return None
    return cls.default_ell if cls.filters_every_sample else scenario.timing.identification_every


def controller_for(scenario: Scenario, truth: TruthModel, reference: ReferenceModel) -> ControlLaw:
    """The ``[controller]`` law, built from what the loop knows before the flight (flightid.control.base)."""
    theta = start_model(scenario, truth)
    n_states = truth.A.shape[0]
    context = {"reference": reference, "input_limits_rad": truth.input_limits_rad,
               "A_start": theta[:, :n_states], "B_start": theta[:, n_states:], "dt": scenario.timing.dt_s,
               "effectiveness_signs": effectiveness_signs(truth) if scenario.monitor.reversal_guard else None}
    return make_law(scenario.controller.law, context=context, options=scenario.controller.options)


def identified_structure(scenario: Scenario, truth: TruthModel) -> ParameterStructure:
    """The unknowns: the ``[estimator] rows`` of [A B]; the other rows are the start model's."""
    rows = scenario.estimator.rows
    unknown = [name for name in rows if name not in truth.state_names]
    if unknown:
        raise InputError(f"estimator.rows: no state {', '.join(map(repr, unknown))}; the states are "
                         f"{', '.join(truth.state_names)}")
    return ParameterStructure.rows_unknown(start_model(scenario, truth), [truth.state_names.index(r) for r in rows],
                                           state_names=truth.state_names, input_names=truth.input_names)


def start_model(scenario: Scenario, truth: TruthModel) -> np.ndarray:
    """[A B] of the ``[estimator] start`` model: the truth (trim) model, or a truth-model JSON file's."""
    start = scenario.estimator.start
    if start == "trim":
        return truth.theta
    model = TruthModel.load(start)
    if model.theta.shape != truth.theta.shape or model.state_names != truth.state_names:
        raise InputError(f"estimator.start = {start!r}: its model has states {', '.join(model.state_names)} and "
                         f"{len(model.input_names)} inputs; expected {', '.join(truth.state_names)} and "
                         f"{len(truth.input_names)}")
    return model.theta


def initial_estimate(scenario: Scenario, truth: TruthModel, structure: ParameterStructure,
                     identifier: RecursiveEstimator) -> ParameterEstimate:
    """The identifier's start: ``initial_fraction`` of the start model's unknowns, uninformed or with
    the stated prior (:class:`~flightid.testbed.scenario.Estimator`)."""
    settings = scenario.estimator
    model = structure.unknowns(start_model(scenario, truth))
    P0 = None
    if settings.prior_relative_std > 0:
        row_largest = np.array([np.max(np.abs(model[structure.rows == row])) for row in structure.rows])
        std = settings.prior_relative_std * np.maximum(np.abs(model), 0.1 * row_largest)
        if not np.all(std > 0):
            raise InputError(f"estimator.prior_relative_std: the start model's rows {sorted(set(settings.rows))} "
                             "hold a row of zeros, which gives no scale for a prior; give prior_relative_std = 0")
        P0 = np.diag(std**2)
    return identifier.initial(q0=model * settings.initial_fraction, P0=P0)


def reference_model_for(scenario: Scenario, truth: TruthModel) -> ReferenceModel:
    """The scenario's reference model, designed on the truth model's continuous matrices."""
    targets = scenario.reference_model
    return ReferenceModel.from_plant(
        A_continuous=truth.A_continuous, B_continuous=truth.B_continuous, dt=scenario.timing.dt_s,
        input_limits_rad=truth.input_limits_rad, feedback=targets.design, axis=truth.axis,
        handling_qualities=HandlingQualities(**targets.targets))


def pilot_for(scenario: Scenario, *, n_samples: int) -> np.ndarray:
    """The pilot's input at samples 0..n_samples (n_samples + 1, m), rad."""
    pilot = scenario.pilot
    return pilot_inputs(times_s=np.arange(n_samples + 1) * scenario.timing.dt_s,
                        amplitudes_rad=np.radians(pilot.amplitudes(scenario.axis)), frequency_hz=pilot.frequency_hz)


#: Each surface's effect on the identified state it mainly moves, whose sign the airframe fixes:
#: the aileron rolls, the rudder sideslips. In a starved experiment (the paper's input) MV's early
#: rudder-to-sideslip estimate can come out reversed; a design on it drives the rudder the wrong
#: way into its stop and the aircraft departs (1 of 100 JSBSim runs at FC2 without excitation). ``[monitor]
#: reversal_guard`` keeps the last good gains instead, which flies a different loop (measured in
#: docs/findings.md, "Departures").
SIGN_DEFINITE_EFFECTS = {"aileron": "p", "rudder": "beta", "elevator": "q"}


def effectiveness_signs(truth: TruthModel) -> np.ndarray:
    """(n, m): the trim model's sign at each of :data:`SIGN_DEFINITE_EFFECTS`, 0 elsewhere."""
    signs = np.zeros_like(truth.B)
    for surface, state in SIGN_DEFINITE_EFFECTS.items():
        if surface in truth.input_names and state in truth.state_names:
            row, column = truth.state_names.index(state), truth.input_names.index(surface)
            signs[row, column] = np.sign(truth.B[row, column])
    return signs


#: Memory a run may take for its history and noise, as a fraction of the machine's.
MEMORY_FRACTION = 0.5


def check_memory(scenario: Scenario, *, n_samples: int, n_columns: int) -> None:
    """Refuse a run whose history would not fit in memory (one line, before anything is allocated)."""
    needed = (n_samples + 1) * (n_columns + 16) * 8
    try:
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") * MEMORY_FRACTION
    except (ValueError, OSError, AttributeError):   # not a POSIX machine: no limit known
        return
    if needed > available:
        fits = available / ((n_columns + 16) * 8) * scenario.timing.dt_s
        raise InputError(f"flight.duration_s = {scenario.flight.duration_s:g} s needs {needed / 2**30:.1f} GiB of "
                         f"history; this machine holds about {fits:.3g} s "
                         f"({MEMORY_FRACTION:.0%} of its {available / MEMORY_FRACTION / 2**30:.0f} GiB)")


def history_columns(truth: TruthModel, parameter_names) -> list[str]:
    """The columns of history.csv (and of :attr:`RunResult.history`), in order (docs/run_folder.md)."""
    return (["time_s"]
            + [f"true_{s}" for s in truth.state_names]
            + [f"measured_{s}" for s in truth.state_names]
            + [f"estimated_{s}" for s in truth.state_names]
            + [f"model_{s}" for s in truth.state_names]
            + [f"pilot_{i}" for i in truth.input_names]
            + [f"excitation_{i}" for i in truth.input_names]
            + [f"control_{i}" for i in truth.input_names]
            + [f"input_{i}" for i in truth.input_names]
            + [f"saturated_{i}" for i in truth.input_names]
            + ["identified"]
            + list(parameter_names)
            + [f"std_{name}" for name in parameter_names])
