"""The run figures: each is written, says its flight condition, and draws what its caption says."""

import dataclasses

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from flightid.evidence.compare import DIVERGED_RELATIVE_ERROR, legend_label
from flightid.evidence.evaluation import evaluation_of
from flightid.evidence.plots import (
    panels,
    parameters_figure,
    plot_parameters,
    plot_prediction,
    plot_roll_rate,
    plot_surfaces,
    roll_rate_figure,
    run_title,
    surfaces_figure,
)
from flightid.evidence.validation_set import validation_set
from flightid.testbed.loop import run_scenario
from flightid.testbed.records import TRACKING_START_S
from flightid.testbed.scenario import Scenario

FLIGHT_S = 24.0


def short_run(**sections):
    return run_scenario(Scenario().replace(flight={"plant": "linear", "duration_s": FLIGHT_S}, **sections))


@pytest.fixture(scope="module")
def run():
    return short_run()


@pytest.fixture(scope="module")
def surface_run():
    return short_run(excitation={"enters": "surface"})


def line_labels(axis) -> list[str]:
    return [line.get_label() for line in axis.get_lines() if not line.get_label().startswith("_")]


def legend_texts(figure):
    legends = list(figure.legends) + [axis.get_legend() for axis in figure.axes if axis.get_legend()]
    return [text for legend in legends for text in legend.get_texts()]


def test_each_run_figure_is_written_and_not_trivial(run, tmp_path):
    results = {"fly ekf/linear": run}
    written = [plot_parameters(results, path=tmp_path / "parameters.png"),
               plot_roll_rate(results, path=tmp_path / "roll_rate.png"),
               plot_surfaces(run, path=tmp_path / "surfaces.png"),
               plot_prediction(validation_set(run.scenario), {"trim model": run.truth.theta,
                                                              "identified": run.final_estimate.theta},
                               path=tmp_path / "prediction.png", title=run_title(results))]
    for path in written:
        assert path.exists() and path.stat().st_size > 40_000, path


def test_every_title_says_the_flight_condition_and_every_legend_is_readable(run):
    for figure in (parameters_figure({"fly": run}), roll_rate_figure({"fly": run}), surfaces_figure(run)):
        title = figure.get_suptitle()
        for part in ("f16 bare airframe", "Mach 0.9", "3000 m", "linear plant", "estimator ekf", "seed 0"):
            assert part in title, (part, title)
        texts = legend_texts(figure)
        assert texts and min(text.get_fontsize() for text in texts) >= 7


def test_the_parameter_figure_has_one_legend_below_and_the_bound_through_the_checkpoints(run):
    figure = parameters_figure({"fly": run})
    assert len(figure.legends) == 1 and not any(axis.get_legend() for axis in figure.axes)
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert any("bound" in label and "Cramér-Rao" in label for label in labels), labels
    evaluation = evaluation_of(run)
    assert list(evaluation.times_s) == [20.0, FLIGHT_S]
    axis = panels(figure)["a11"]
    grey = [c for c in axis.collections if np.allclose(c.get_facecolor()[0][:3], 0.5)]
    assert len(grey) == 1                                   # one band, from the first checkpoint to the end
    x = grey[0].get_paths()[0].vertices[:, 0]
    assert x.min() == pytest.approx(20.0) and x.max() == pytest.approx(FLIGHT_S)
    y = grey[0].get_paths()[0].vertices[:, 1]
    reachable, bound = evaluation.reachable[:, 0], evaluation.bound_std[:, 0]
    assert y.min() == pytest.approx(np.min(reachable - 2 * bound))
    assert y.max() == pytest.approx(np.max(reachable + 2 * bound))


def test_the_roll_rate_figure_has_the_error_and_where_tracking_is_scored(run):
    figure = roll_rate_figure({"fly": run})
    named = panels(figure)
    assert set(named) == {"roll_rate", "roll_rate_error", "bank"}
    error_axis = named["roll_rate_error"]
    error = np.degrees(run.column("true_p") - run.column("model_p"))
    assert any(len(line.get_ydata()) == len(error) and np.allclose(line.get_ydata(), error)
               for line in error_axis.get_lines())
    spans = [patch for patch in error_axis.patches if patch.get_gid() == "tracking_scored"]
    assert len(spans) == 1 and spans[0].get_x() == pytest.approx(TRACKING_START_S)
    assert spans[0].get_x() + spans[0].get_width() == pytest.approx(FLIGHT_S)
    assert "tracking is scored" in error_axis.get_title()
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert any(label.startswith("tracking scored") for label in labels)
    assert any("RMS error after 15 s" in label for label in labels)


def test_an_excitation_through_the_reference_model_is_drawn_on_the_pilots_input(run):
    figure = surfaces_figure(run)
    named = panels(figure)
    assert set(named) == {"reference_input", "surface_aileron", "surface_rudder", "sideslip"}
    for name in ("aileron", "rudder"):
        labels = line_labels(named[f"surface_{name}"])
        assert not any("excitation" in label for label in labels), labels
        assert "command" in labels and any(label.startswith("identifier's input") for label in labels)
        commanded = {line.get_label(): line.get_ydata() for line in named["reference_input"].get_lines()}
        np.testing.assert_allclose(commanded[f"{name}: pilot + excitation"],
                                   np.degrees(run.column(f"pilot_{name}") + run.column(f"excitation_{name}")))
        surface = {line.get_label(): line for line in named[f"surface_{name}"].get_lines()}
        given = next(line for label, line in surface.items() if label.startswith("identifier's input"))
        np.testing.assert_allclose(given.get_ydata(), np.degrees(run.column(f"input_{name}")))
        assert given.get_drawstyle() == "steps-pre"             # the mean over the sample that ends there


def test_an_excitation_at_the_surfaces_is_drawn_there(surface_run):
    named = panels(surfaces_figure(surface_run))
    assert not any("excitation" in label for label in line_labels(named["reference_input"]))
    for name in ("aileron", "rudder"):
        lines = {line.get_label(): line.get_ydata() for line in named[f"surface_{name}"].get_lines()}
        excitation = next(y for label, y in lines.items() if label.startswith("excitation"))
        np.testing.assert_allclose(excitation, np.degrees(surface_run.column(f"excitation_{name}")))


def scaled_estimates(result, *, factor: float, columns: str = ""):
    """A copy of ``result`` with its estimates (or their ``std_`` columns) growing to ``factor``
    times their value over the run: a run that diverges, or one whose band is wide."""
    history = result.history.copy()
    indices = [result.columns.index(f"{columns}{name}") for name in result.parameter_names]
    history[:, indices] *= np.linspace(1.0, factor, len(history))[:, None]
    return dataclasses.replace(result, history=history)


def test_a_diverged_run_does_not_swamp_the_others(run):
    alone = panels(parameters_figure({"ekf": run}))
    both = panels(parameters_figure({"ekf": run, "ekf (diverged)": scaled_estimates(run, factor=20.0)},
                                    failed=["ekf (diverged)"]))
    diverged_colour = to_rgb("C1")
    for name, axis in alone.items():
        assert both[name].get_ylim() == pytest.approx(axis.get_ylim()), name
        assert not any(np.allclose(to_rgb(collection.get_facecolor()[0]), diverged_colour)
                       for collection in both[name].collections), name          # its band is not drawn


def test_a_band_wider_than_the_panel_is_left_out_and_said(run):
    wide = scaled_estimates(run, factor=1e4, columns="std_")
    figure = parameters_figure({"ekf": run, "ekf, wide": wide})
    for axis in panels(figure).values():
        assert axis.get_title().startswith(axis.get_gid())
        assert axis.get_title().splitlines()[1].startswith("no band, wider than the panel: ")
        assert axis.get_title().endswith("ekf, wide")


def test_the_comparison_marks_a_diverged_or_stopped_run():
    summary = {"completed": True, "duration_s": 60.0,
               "identification": {"worst_sensitive_relative_error_vs_reachable": [0.5, 0.05]}}
    assert legend_label("ekf", summary) == "ekf"
    worse = {**summary, "identification": {"worst_sensitive_relative_error_vs_reachable":
                                           [0.5, 1.5 * DIVERGED_RELATIVE_ERROR]}}
    assert legend_label("iv", worse) == "iv (diverged)"
    assert legend_label("sa", {**summary, "completed": False, "duration_s": 12.4,
                               "end_reason": "left the envelope"}) == "sa (stopped at 12.4 s)"
