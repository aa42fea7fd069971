"""What a run's models predict on the validation manoeuvres of the aircraft as it is.

The first yardstick of an identification: each model is simulated on the validation set
(:mod:`flightid.evidence.validation_set`) of the aircraft as it is at the moment judged, and scored
by its simulation fit and one-step NRMSE per state (:mod:`flightid.identification.prediction`).
Scored, at each checkpoint (:data:`~flightid.evidence.evaluation.CHECKPOINTS_S` and the end):

- ``identified``: the identifier's model then (its unknowns, the known rows of the structure);
- ``trim``: the trim linearisation as linearised (it knows no change of the aircraft);
- ``reachable``: the reachable model of the pairs flown by then (the noise-free equation-error
  fit of the training flight, of the aircraft as it is);

and at the end the ceilings of the structure: ``trim, changed`` (the trim model with the
aircraft's change in it, when it changed), the best output-error model of the training flight
(what its data allowed), and the best equation-error and output-error models of each group's
validation flights themselves (what the model class allows).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightid.aircraft.truth_model import TruthModel
from flightid.errors import InputError
from flightid.evidence.evaluation import CHECKPOINTS_S, FlownPairs, evaluation_of
from flightid.evidence.validation_set import SEGMENT_S, ValidationSet, validation_set
from flightid.identification.prediction import equation_error_model, output_error_model
from flightid.identification.structure import ParameterStructure
from flightid.testbed.parts import identified_structure, truth_for
from flightid.testbed.scenario import Scenario

#: The models scored at every checkpoint, and the ceilings scored at the end.
CHECKPOINT_MODELS = ("identified", "trim", "reachable")
CEILINGS = ("trim, changed", "best output-error, training", "best equation-error, validation",
            "best output-error, validation")


@dataclass(frozen=True, eq=False)
class Prediction:
    """A run's models scored on the validation set.

    Attributes
    ----------
    groups, state_names : tuple of str
    manoeuvres : dict
        Each group's flights (labels).
    times_s : ndarray (checkpoints,)
    fit, nrmse : dict of str to ndarray (checkpoints, groups, n)
        Per model of :data:`CHECKPOINT_MODELS`: simulation fit % and one-step NRMSE.
    ceilings : dict of str to ndarray (groups, n)
        Fit % at the end of each model of :data:`CEILINGS` the run has.
    segment_s : float
    changed_at_s : float
        When the aircraft changed (inf: never); checkpoints from then on are scored on the changed
        aircraft's set.
    incomplete : dict
        Why each validation flight that did not complete ended (label: end reason); a group with no
        completed flight is not in ``groups``.
    """

    groups: tuple[str, ...]
    state_names: tuple[str, ...]
    manoeuvres: dict
    times_s: np.ndarray
    fit: dict
    nrmse: dict
    ceilings: dict
    segment_s: float
    changed_at_s: float
    incomplete: dict

    def margin(self, model: str = "identified", *, over: str = "trim") -> np.ndarray:
        """fit(model) - fit(over), points (checkpoints, groups, n)."""
        return self.fit[model] - self.fit[over]

    def summary(self) -> dict:
        """The ``prediction`` table of ``summary.json``."""
        return {"groups": list(self.groups), "states": list(self.state_names), "manoeuvres": self.manoeuvres,
                "checkpoints_s": self.times_s.tolist(), "segment_s": self.segment_s,
                "changed_at_s": None if math.isinf(self.changed_at_s) else self.changed_at_s,
                "fit_percent": {model: values.tolist() for model, values in self.fit.items()},
                "one_step_nrmse": {model: values.tolist() for model, values in self.nrmse.items()},
                "ceilings_fit_percent": {model: values.tolist() for model, values in self.ceilings.items()},
                "incomplete": self.incomplete}

    def row(self) -> dict[str, float]:
        """Flat figures for a results table: ``fit_<model>_<group>_<state>_at_<t>s`` at each checkpoint
        of :data:`~flightid.evidence.evaluation.CHECKPOINTS_S` (NaN where the run was shorter) and
        ``..._end`` at its end, and ``fit_<ceiling>_<group>_<state>`` for the ceilings."""
        row = {}
        for model, values in self.fit.items():
            for t in CHECKPOINTS_S:
                i = next((i for i, s in enumerate(self.times_s) if math.isclose(s, t, abs_tol=1e-6)), None)
                row.update(self._cells(f"fit_{model}", f"_at_{t:g}s", None if i is None else values[i]))
            row.update(self._cells(f"fit_{model}", "_end", values[-1]))
        for model, values in self.ceilings.items():
            row.update(self._cells("fit_" + model.replace(", ", "_").replace(" ", "_").replace("-", "_"), "", values))
        return row

    def _cells(self, prefix: str, suffix: str, values) -> dict[str, float]:
        """``{prefix}_{group}_{state}{suffix}``: the (groups, n) values, NaN for None."""
        return {f"{prefix}_{group}_{state}{suffix}": math.nan if values is None else float(values[g, j])
                for g, group in enumerate(self.groups) for j, state in enumerate(self.state_names)}


def predict(result, *, ceilings: bool = True) -> Prediction:
    """Score a run's models on the validation set of its aircraft (module docstring); ``ceilings``
    False leaves out the output-error ceilings (least-squares fits, the costly part)."""
    structure: ParameterStructure = result.structure
    truth, scenario = result.truth, result.scenario
    flown = FlownPairs.of(result)
    changed_at = scenario.faults.model_change_time_s
    sets = {row >= flown.change_row: validation_set(scenario, aircraft=scenario.faults.aircraft_at(t))
            for row, t in zip(flown.rows, flown.times_s, strict=True)}
    groups = sets[flown.rows[-1] >= flown.change_row].groups
    estimates = result.history[:, [result.columns.index(name) for name in structure.names]]
    models = {after: [] for after in sets}          # (model, checkpoint, [A B]) to score on each set
    for checkpoint, (row, q) in enumerate(zip(flown.rows, evaluation_of(result).reachable, strict=True)):
        reachable = structure.theta_from(np.where(np.isfinite(q), q, structure.unknowns(truth.theta)))
        for model, theta in (("identified", structure.theta_from(estimates[row])), ("trim", truth.theta),
                             ("reachable", reachable)):
            models[row >= flown.change_row].append((model, checkpoint, theta))
    fit = {model: [None] * len(flown.rows) for model in CHECKPOINT_MODELS}
    nrmse = {model: [None] * len(flown.rows) for model in CHECKPOINT_MODELS}
    for after, scored_here in models.items():
        scored = _scored(sets[after], np.array([theta for *_, theta in scored_here]), groups)
        for i, (model, checkpoint, _) in enumerate(scored_here):
            fit[model][checkpoint] = scored["fit"][i]
            nrmse[model][checkpoint] = scored["nrmse"][i]
    final_set = sets[flown.rows[-1] >= flown.change_row]
    at_end = {}
    changed = scenario.faults.aircraft_at(math.inf).changed_model(truth.theta, n_states=structure.n_states)
    if flown.rows[-1] >= flown.change_row and not np.array_equal(changed, truth.theta):
        at_end["trim, changed"] = _scored(final_set, changed, groups)["fit"]
    if ceilings:
        x, u = flown.trajectory()
        if len(u) > final_set.segment_samples:
            trained = output_error_model(structure, [(x, u)], segment_samples=final_set.segment_samples,
                                         start=reachable)
            at_end["best output-error, training"] = _scored(final_set, trained, groups)["fit"]
        for model, values in _class_ceilings(final_set, _structure_key(structure, truth.theta)).items():
            at_end[model] = np.array([values[g] for g in groups])
    return Prediction(
        groups=groups, state_names=truth.state_names,
        manoeuvres={g: [f.manoeuvre.label for f in final_set.flights if f.manoeuvre.group == g] for g in groups},
        times_s=flown.times_s, fit={m: np.array(v) for m, v in fit.items()},
        nrmse={m: np.array(v) for m, v in nrmse.items()}, ceilings=at_end, segment_s=SEGMENT_S, changed_at_s=changed_at,
        incomplete={f.manoeuvre.label: f.end_reason for f in final_set.flights if f.end_reason != "completed"})


def model_fits(scenario, models: dict, *, structure: ParameterStructure, aircraft=None) -> tuple[ValidationSet, dict]:
    """The validation set of ``scenario``'s aircraft (with the changes ``aircraft``), and the fit %
    (groups, n) of each of ``models`` (label: [A B]) on it, then of the ceilings of ``structure``
    (the best equation-error and output-error models of each group's own flights)."""
    validation = validation_set(scenario, aircraft=aircraft)
    fits = {label: validation.score(theta)["fit"] for label, theta in models.items()}
    ceilings = _class_ceilings(validation, _structure_key(structure, structure.theta))
    for model, values in ceilings.items():
        fits[model] = np.array([values[g] for g in validation.groups])
    return validation, fits


def model_to_validate(path: Path, *, plant: str | None, where: str = "model"):
    """(label, [A B], scenario, structure, the aircraft's changes) of a run folder's final model or of
    a truth-model JSON file, scored on the validation set of the aircraft it was flown or linearised on.

    ``plant`` (None: the run's, or "jsbsim" for a JSON file) is the plant of the validation flights;
    ``where`` names the path in an error (``flightid validate`` passes ``"--model"``).
    """
    path = Path(path)
    if path.is_dir():
        config, summary_path = path / "config.toml", path / "summary.json"
        if not (config.exists() and summary_path.exists()):
            raise InputError(f"{where} {path}: a run folder holds config.toml and summary.json; expected a run "
                             "folder or a truth-model JSON file")
        scenario = Scenario.load(config)
        summary = json.loads(summary_path.read_text())
        final = summary.get("parameters", {}).get("final")
        if not final:
            raise InputError(f"{where} {path}: summary.json holds no final parameters (the run identified nothing)")
        if plant:
            scenario = scenario.replace(flight={"plant": plant})
        structure = identified_structure(scenario, truth_for(scenario))
        if list(structure.names) != summary["parameters"]["names"]:
            raise InputError(f"{where} {path}: its parameters {summary['parameters']['names']} are not those of "
                             f"its config.toml ({list(structure.names)})")
        aircraft = scenario.faults.aircraft_at(summary.get("duration_s", scenario.flight.duration_s))
        return (f"{summary['estimator']} at {summary.get('duration_s', 0):g} s",
                structure.theta_from(final), scenario, structure, aircraft)
    return truth_model_to_validate(TruthModel.load(path), plant=plant, label=path.name)


def truth_model_to_validate(model: TruthModel, *, plant: str | None, label: str):
    """(label, [A B], scenario, structure, None) of a truth model, scored on the validation set of the
    aircraft it was linearised on (the default scenario at its condition and sample time, on
    ``plant``, default "jsbsim")."""
    condition = model.condition
    scenario = Scenario().replace(flight={"plant": plant or "jsbsim", "mach": condition.mach,
                                          "altitude_m": condition.altitude_m, "aircraft": model.aircraft,
                                          "airframe": model.airframe}, timing={"dt_s": model.dt})
    return label, model.theta, scenario, identified_structure(scenario, model), None


def _scored(validation: ValidationSet, theta: np.ndarray, groups: tuple[str, ...]) -> dict:
    """The set's scores of theta [A B] (or a stack of them) over ``groups`` (NaN for a group the set
    has no flight of)."""
    scored = validation.score(theta)
    rows = {g: i for i, g in enumerate(validation.groups)}
    missing = np.full((*np.shape(theta)[:-2], len(validation.state_names)), np.nan)
    return {key: np.stack([values[..., rows[g], :] if g in rows else missing for g in groups], axis=-2)
            if groups else values for key, values in scored.items()}


def _structure_key(structure: ParameterStructure, fallback: np.ndarray) -> tuple:
    """A hashable form of the structure, its unknowns at ``fallback``'s values."""
    theta = structure.theta_from(structure.unknowns(fallback))
    return structure.mask.tobytes(), structure.mask.shape, theta.tobytes()


@functools.lru_cache(maxsize=32)
def _class_ceilings(validation: ValidationSet, key: tuple) -> dict:
    """The best equation-error and output-error models of the structure (``key``:
    :func:`_structure_key`) on each group's own validation flights, scored there: computed once
    per set and structure."""
    mask = np.frombuffer(key[0], dtype=bool).reshape(key[1])
    theta = np.frombuffer(key[2]).reshape(key[1])
    structure = ParameterStructure(mask=mask, theta=theta)
    best = {"best equation-error, validation": {}, "best output-error, validation": {}}
    for g, group in enumerate(validation.groups):
        flights = validation.trajectories(group)
        ee = equation_error_model(structure, flights, fallback=theta)
        oe = output_error_model(structure, flights, segment_samples=validation.segment_samples, start=ee)
        best["best equation-error, validation"][group] = validation.score(ee)["fit"][g]
        best["best output-error, validation"][group] = validation.score(oe)["fit"][g]
    return best
