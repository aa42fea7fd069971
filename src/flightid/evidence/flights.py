"""One scenario flown into a run folder: the closed loop with its recorder, telemetry and plots.

What ``flightid fly`` and each estimator of ``flightid compare`` do.
"""

from __future__ import annotations

from pathlib import Path

from flightid.aircraft.truth_model import TruthModel
from flightid.evidence.evaluation import scored_summary
from flightid.evidence.plots import (
    plot_parameters,
    plot_prediction,
    plot_roll_rate,
    plot_surfaces,
    run_title,
    tracking_figure_name,
)
from flightid.evidence.predictions import predict
from flightid.evidence.validation_set import validation_set
from flightid.testbed.loop import ClosedLoop
from flightid.testbed.records import RunResult
from flightid.testbed.run_folder import RunRecorder
from flightid.testbed.scenario import Scenario
from flightid.testbed.telemetry.observer import TelemetryObserver


def fly_once(scenario: Scenario, *, out: Path, label: str, truth: TruthModel | None = None, noise=None,
             progress=None) -> tuple[RunResult, dict]:
    """Run ``scenario`` into the run folder ``out``; return (result, summary). The summary holds
    what its models predict on the validation set of the aircraft (``prediction``).

    ``progress(k, n)`` is called after every sample (a progress bar). The telemetry link opens
    before the run folder, so a link that cannot open leaves no folder behind.
    """
    out = Path(out)
    loop = ClosedLoop(scenario, truth=truth, noise=noise)
    link = None
    if scenario.telemetry.mavlink or scenario.telemetry.tlog:
        link = TelemetryObserver.from_scenario(scenario, parameter_names=loop.parts.structure.names,
                                               initial_state=loop.plant.state())
    try:
        recorder = RunRecorder(out, scenario, columns=loop.columns)
        observers = (recorder,) if link is None else (recorder, link)
        result = loop.run(observers=observers, progress=progress)
    finally:
        if link is not None:
            link.close()
    extra = {"telemetry": link.report()} if link is not None else {}
    if result.identified_any:
        extra["prediction"] = predict(result).summary()
    summary = recorder.finish(result, summary={**scored_summary(result), **extra})
    results = {label: result}
    if result.identified_any:
        validation = validation_set(scenario, aircraft=scenario.faults.aircraft_at(result.column("time_s")[-1]))
        if validation.groups:         # (none when no validation flight completed: nothing to draw)
            plot_prediction(validation, path=out / "prediction.png",
                            models={"trim model": result.truth.theta, label: result.final_estimate.theta},
                            title=run_title(results))
    if len(result.history):              # (a run stopped before its first sample has nothing to draw)
        plot_parameters(results, path=out / "parameters.png")
        plot_roll_rate(results, path=out / tracking_figure_name(scenario.axis))
        plot_surfaces(result, path=out / "surfaces.png")
    return result, summary
