"""flightid from Python: fly a scenario, judge a model, linearise the aircraft, identify recorded data.

The functions a notebook starts from, each a thin layer over the testbed that returns its values:

- :func:`fly` flies one scenario (into a run folder, if asked, exactly as ``flightid fly`` does)
  and returns a :class:`Flight`: the run's result, its parameters scored, its models' predictions;
- :func:`validate` scores any model on the validation flights of an aircraft, as
  ``flightid validate --model`` does;
- :func:`linearize` builds the truth model at a flight condition, as ``flightid linearize`` does;
- ``identify`` (:func:`flightid.identification.recorded.identify`) runs an identifier on
  recorded arrays.

``import flightid`` stays light: this module, and with it the testbed, numba, SciPy and JSBSim, is
imported on the first use of one of its names (``flightid.fly``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightid.aircraft.catalogue import condition_for
from flightid.aircraft.condition import EDWARDS_AFB_LATITUDE_DEG, EDWARDS_AFB_LONGITUDE_DEG
from flightid.aircraft.truth_model import DEFAULT_DT_S, TruthModel, build_truth_model
from flightid.arrays import as_array, read_only
from flightid.errors import InputError
from flightid.evidence.evaluation import Evaluation, evaluation_of, scored_summary
from flightid.evidence.flights import fly_once
from flightid.evidence.predictions import Prediction, model_fits, model_to_validate, predict, truth_model_to_validate
from flightid.evidence.validation_set import validation_set
from flightid.files import read_text
from flightid.identification.recorded import identify
from flightid.testbed.loop import run_scenario
from flightid.testbed.parts import identified_structure, truth_for
from flightid.testbed.records import RunResult
from flightid.testbed.scenario import Scenario

__all__ = ["Flight", "fly", "identify", "linearize", "validate"]


@dataclass(frozen=True, eq=False)
class Flight:
    """One scenario flown by :func:`fly`: the run's result and what it is scored by.

    Attributes
    ----------
    scenario : Scenario
        The scenario flown (with the sections given to :func:`fly` applied).
    result : RunResult
        The run itself: its history, counts, events and final estimate.
    evaluation : Evaluation or None
        The identified parameters scored against the trim and reachable models and the bound
        (:func:`~flightid.evidence.evaluation.evaluate`); None when the run ended before the
        identifier absorbed a pair.
    prediction : Prediction or None
        The run's models scored on the validation flights of its aircraft
        (:func:`~flightid.evidence.predictions.predict`); None as ``evaluation``.
    folder : pathlib.Path or None
        The run folder written (``out`` of :func:`fly`), or None.
    """

    scenario: Scenario
    result: RunResult
    evaluation: Evaluation | None
    prediction: Prediction | None
    folder: Path | None = None

    @property
    def label(self) -> str:
        """The run's name in plots and tables as ``flightid fly`` gives it, e.g. ``"fly ekf/linear"``."""
        return _run_label(self.scenario)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The identified entries of [A B], ``a11`` to ``b32`` for the paper's structure."""
        return self.result.parameter_names

    @property
    def times_s(self) -> np.ndarray:
        """The time of each sample, s (the rows of :attr:`estimates` and :meth:`history`)."""
        return self.history("time_s")

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """Each identified parameter's estimate over time, name -> (samples,) read-only array, in
        the order of :attr:`parameter_names` (the columns of the same names of ``history.csv``)."""
        return {name: self.history(name) for name in self.parameter_names}

    def history(self, column: str) -> np.ndarray:
        """One column of the run's history (``history.csv``, docs/run_folder.md), read-only.

        Parameters
        ----------
        column : str
            A column name: ``time_s``, ``true_p``, ``measured_beta``, ``control_rudder``, ``a11``,
            ``std_a11``, ... (the ``columns`` of :class:`~flightid.testbed.records.RunResult`).

        Returns
        -------
        ndarray (samples,)

        Raises
        ------
        InputError
            No column of that name.
        """
        if column not in self.result.columns:
            raise InputError(f"Flight.history: no column {column!r}; expected one of: {', '.join(self.result.columns)}")
        return read_only(self.result.column(column))

    def summary(self) -> dict:
        """The run's figures: the ``summary.json`` of its run folder (docs/run_folder.md).

        With a run folder, the file as written; without one, the same keys computed from the run
        (the ``prediction`` table included, ``telemetry`` left out: no link was open).
        """
        if self.folder is not None:
            return json.loads(read_text(self.folder / "summary.json", what="a run's summary"))
        extra = {"prediction": self.prediction.summary()} if self.prediction is not None else {}
        return {**scored_summary(self.result), **extra}

    def figures(self, folder: str | Path) -> list[Path]:
        """Draw the run's plots into ``folder`` (made if missing), as ``flightid fly`` draws them:
        ``parameters.png``, ``roll_rate.png``, ``surfaces.png`` and, when the run identified,
        ``prediction.png`` (files of those names are replaced).

        Parameters
        ----------
        folder : str or pathlib.Path

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        from flightid.evidence.plots import plot_parameters, plot_prediction, plot_roll_rate, plot_surfaces, run_title

        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise InputError(f"Flight.figures: {folder} is a file; expected a folder to draw the plots into")
        folder.mkdir(parents=True, exist_ok=True)
        results = {self.label: self.result}
        paths = [plot_parameters(results, path=folder / "parameters.png"),
                 plot_roll_rate(results, path=folder / "roll_rate.png"),
                 plot_surfaces(self.result, path=folder / "surfaces.png")]
        if self.prediction is not None:
            aircraft = self.scenario.faults.aircraft_at(self.times_s[-1])
            models = {"trim model": self.result.truth.theta, self.label: self.result.final_estimate.theta}
            paths.append(plot_prediction(validation_set(self.scenario, aircraft=aircraft), models,
                                         path=folder / "prediction.png", title=run_title(results)))
        return paths


def fly(scenario: Scenario | str | Path | None = None, *, out: str | Path | None = None,
        **sections: Mapping) -> Flight:
    """Fly one scenario and return the run with its scores.

    Parameters
    ----------
    scenario : Scenario, str, pathlib.Path or None
        The scenario, a scenario TOML file (a run folder's ``config.toml`` flies that run again),
        or None for the default one (the paper's FC2 experiment on JSBSim, 60 s, the EKF).
    out : str, pathlib.Path or None
        A new or empty folder to write the run folder into, exactly as ``flightid fly --out``
        does (docs/run_folder.md); None: nothing is written.
    **sections : dict
        Tables of the scenario file whose keys replace the scenario's, as
        :meth:`Scenario.replace <flightid.testbed.scenario.Scenario.replace>` does, read with the
        file's checks: ``flight={"plant": "linear", "duration_s": 60}``,
        ``estimator={"method": "mv"}``.

    Returns
    -------
    Flight

    Raises
    ------
    InputError
        An unreadable scenario, an unknown table or key, a value out of range, an ``out`` that
        holds files already, or a MAVLink link asked for without ``out``.

    Examples
    --------
    >>> import flightid
    >>> flight = flightid.fly(flight={"plant": "linear", "duration_s": 20})     # doctest: +SKIP
    >>> flight.estimates["a11"][-1], flight.prediction.fit["identified"][-1]     # doctest: +SKIP
    """
    chosen = _with_sections(_scenario_from(scenario), sections)
    if out is None:
        if chosen.telemetry.mavlink or chosen.telemetry.tlog:
            raise InputError("fly: the scenario's [telemetry] opens a MAVLink link or a .tlog, which flies into a "
                             "run folder; expected out= a new or empty folder (or no telemetry)")
        folder, result = None, run_scenario(chosen)
    else:
        folder = _new_folder(Path(out))
        result, _ = fly_once(chosen, out=folder, label=_run_label(chosen))
    identified = result.identified_any
    return Flight(scenario=chosen, result=result, evaluation=evaluation_of(result) if identified else None,
                  prediction=predict(result) if identified else None, folder=folder)


def validate(model, *, scenario: Scenario | None = None, label: str | None = None) -> dict[str, np.ndarray]:
    """Score a model on the validation flights of an aircraft, as ``flightid validate --model`` does.

    Each model is simulated on the validation set (docs/prediction.md): fresh flights of the
    aircraft as it is, in 10 s segments each restarted from the true state.

    Parameters
    ----------
    model : array_like, str, pathlib.Path, TruthModel or Flight
        The discrete [A B] (n, n+m); a run folder (its final model) or a truth-model JSON file; a
        :class:`~flightid.aircraft.truth_model.TruthModel`; or a :class:`Flight` (its final model).
    scenario : Scenario, optional
        Whose aircraft the validation flights are flown on (its plant, flight condition, sample
        time, excitation, and the changes its faults have made to the aircraft by the end of its
        flight). Default: the run's scenario for a run folder or a Flight (the aircraft as it is at
        the run's end), the default scenario at the model's condition and sample time for a truth
        model (on JSBSim), the default scenario for an array.
    label : str, optional
        The model's key in the result. Default: ``"<method> at <t> s"`` for a run, the file's name
        for a JSON file, ``"truth model, <condition>"`` for a TruthModel, ``"model"`` for an array.

    Returns
    -------
    dict of str to ndarray (groups, n)
        The fit % (100: perfect, 0: no better than predicting trim) per validation group (regime,
        other, small: :data:`~flightid.evidence.validation_set.GROUPS`) and state (p, r, beta, phi)
        of the model, then of the ``"trim model"``, then of the ceilings of the run's structure (the
        best equation-error and output-error models of each group's own flights), as
        :func:`~flightid.evidence.predictions.model_fits` gives them.

    Raises
    ------
    InputError
        A model of the wrong shape or type, or a path that is neither a run folder nor a
        truth-model file.
    """
    plant = scenario.flight.plant if scenario is not None else None
    if isinstance(model, Flight):
        end_s = float(model.times_s[-1])
        own = (f"{model.scenario.estimator.method} at {end_s:g} s",
               model.result.structure.theta_from(model.result.final_parameters), model.scenario,
               model.result.structure, model.scenario.faults.aircraft_at(end_s))
    elif isinstance(model, (str, Path)):
        own = model_to_validate(Path(model), plant=plant, where="validate: model")
    elif isinstance(model, TruthModel):
        own = truth_model_to_validate(model, plant=plant, label=f"truth model, {model.condition.label}")
    else:
        default = scenario or Scenario()
        truth = truth_for(default)
        theta = as_array(model, "model", truth.theta.shape, finite=True)
        own = ("model", theta, default, identified_structure(default, truth), None)
    own_label, theta, own_scenario, structure, aircraft = own
    if scenario is not None:
        own_scenario, aircraft = scenario, scenario.faults.aircraft_at(scenario.flight.duration_s)
    trim = truth_for(own_scenario).theta
    if theta.shape != trim.shape:
        raise InputError(f"validate: model {theta.shape}; expected [A B] of the scenario's aircraft, {trim.shape}")
    _, fits = model_fits(own_scenario, {label or own_label: theta, "trim model": trim}, structure=structure,
                         aircraft=aircraft)
    return fits


def linearize(*, mach: float | None = None, altitude_m: float | None = None, aircraft: str = "f16",
              airframe: str = "bare", dt: float = DEFAULT_DT_S, heading_deg: float = 0.0,
              latitude_deg: float = EDWARDS_AFB_LATITUDE_DEG,
              longitude_deg: float = EDWARDS_AFB_LONGITUDE_DEG, axis: str = "lateral") -> TruthModel:
    """The truth model at a flight condition, as ``flightid linearize`` builds it.

    Trims the JSBSim aircraft wings-level, linearises it, keeps the block of ``axis`` (lateral: p,
    r, beta, phi; aileron, rudder; longitudinal: V, alpha, q, theta; elevator) and discretises it
    by zero-order hold
    (:func:`~flightid.aircraft.truth_model.build_truth_model`; built once per process).

    Parameters
    ----------
    mach : float, optional
        Trim Mach number (default: the aircraft's own, FC2's 0.9 for the F-16).
    altitude_m : float, optional
        Trim altitude above mean sea level, m (default: the aircraft's own, FC2's 3000 for the F-16).
    aircraft : str
        A JSBSim model of the wheel (``"f16"``, ``"737"``, ``"c172p"``, ...).
    airframe : str
        ``"bare"``: the surfaces follow the commands; ``"augmented"``: as shipped, with its
        stability loops.
    dt : float
        Sample time of the discrete model, s.
    heading_deg, latitude_deg, longitude_deg : float
        True heading at trim and the start point, degrees.
    axis : str
        ``"lateral"`` or ``"longitudinal"``.

    Returns
    -------
    TruthModel
        ``.A``, ``.B``, ``.theta`` = [A B], the continuous model, the trim point and the modes.
    """
    condition = condition_for(aircraft, mach=mach, altitude_m=altitude_m, heading_deg=heading_deg,
                              latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    return build_truth_model(condition=condition, aircraft=aircraft, airframe=airframe, dt=dt, axis=axis)


def _run_label(scenario: Scenario) -> str:
    return f"fly {scenario.estimator.method}/{scenario.flight.plant}"


def _scenario_from(scenario) -> Scenario:
    if scenario is None:
        return Scenario()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return Scenario.load(scenario)
    raise InputError(f"fly: scenario is a {type(scenario).__name__}; expected a Scenario, a path to a scenario "
                     "TOML file, or None for the default")


def _with_sections(scenario: Scenario, sections: Mapping) -> Scenario:
    """``scenario`` with each section's keys replaced, read as the scenario file's tables are."""
    if not sections:
        return scenario
    tables = scenario.to_dict()
    for name, values in sections.items():
        if not isinstance(values, Mapping):
            raise InputError(f"fly: {name}={values!r}; expected a dict of the [{name}] table's keys, e.g. "
                             "flight={'duration_s': 30}")
        given = {key: list(value) if isinstance(value, tuple) else value for key, value in values.items()}
        tables[name] = {**tables.get(name, {}), **given}
    return Scenario.from_dict(tables, source="fly")


def _new_folder(out: Path) -> Path:
    """``out`` if it is a new or an empty folder (nothing is overwritten)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"fly: out {out} is a file; expected a new or empty folder")
    if out.is_dir() and any(out.iterdir()):
        raise InputError(f"fly: out {out}: the folder holds files already; expected a new or empty folder")
    return out
