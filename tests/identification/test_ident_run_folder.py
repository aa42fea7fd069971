"""``flightid identify`` on a run folder's history.csv: what its config.toml says is used, gaps,
refused pairs, the written results, and which runs it reproduces (and why MV's does not)."""

import csv
import json
import shutil

import numpy as np
import pytest

from flightid.aircraft.truth_model import build_truth_model
from flightid.cli import main
from flightid.commands import identify as identify_command
from flightid.identification import identify
from flightid.testbed.loop import ClosedLoop
from flightid.testbed.scenario import Scenario

SHORT_LINEAR = {"plant": "linear", "duration_s": 20.0}


@pytest.fixture
def draw_figure():
    """Asked for by the test that looks at estimates.png."""


@pytest.fixture(autouse=True)
def no_figure(request, monkeypatch):
    """The figure takes a second to draw; only the test that asks for ``draw_figure`` draws it."""
    if "draw_figure" not in request.fixturenames:
        monkeypatch.setattr(identify_command, "plot_estimates", lambda result, *, path, bound: path.touch())


@pytest.fixture(scope="module")
def wls_run(tmp_path_factory):
    """A 20 s WLS run on the linear plant, as ``flightid fly`` writes it."""
    folder = tmp_path_factory.mktemp("runs") / "wls"
    assert main(["fly", "--plant", "linear", "--duration", "20", "--estimator", "wls", "--out", str(folder)]) == 0
    return folder


def read_history(folder):
    with open(folder / "history.csv") as handle:
        header = next(csv.reader(handle))
    return header, np.loadtxt(folder / "history.csv", delimiter=",", skiprows=1)


def identified(capsys, csv_path, out, *options):
    """(printed text, estimates.json) of ``flightid identify`` on ``csv_path``."""
    assert main(["identify", "--csv", str(csv_path), "--out", str(out), *options]) == 0
    return capsys.readouterr().out, json.loads((out / "estimates.json").read_text())


def fly_in_process(scenario, *, capture_cross_covariance=False):
    """(loop, result, the input-noise cross-covariance the loop gave each identification)."""
    loop = ClosedLoop(scenario)
    given = []
    if capture_cross_covariance:
        update = loop.parts.identifier.update

        def recording_update(estimate, **pair):
            given.append(pair["input_noise_cross_covariance"])
            return update(estimate, **pair)

        loop.parts.identifier.update = recording_update
    return loop, loop.run(), given


def write_run_folder(folder, result):
    """A run folder written from a result in this process (as ``fly`` would, every digit kept)."""
    folder.mkdir()
    result.scenario.save(folder / "config.toml")
    np.savetxt(folder / "history.csv", result.history, delimiter=",", header=",".join(result.columns), comments="",
               fmt="%.17g")
    (folder / "summary.json").write_text(json.dumps({"counts": result.counts.as_dict()}))
    return folder / "history.csv"


def copy_run(source, target, *, keep_row=lambda row, cells: cells):
    """``source``'s run folder at ``target``, each data row of history.csv through ``keep_row``
    (which returns the row's cells, changed or not, or None to drop it)."""
    target.mkdir()
    for name in ("config.toml", "summary.json"):
        shutil.copy(source / name, target / name)
    with open(source / "history.csv") as handle:
        rows = list(csv.reader(handle))
    with open(target / "history.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(rows[0])
        for row, cells in enumerate(rows[1:]):
            kept = keep_row(row, cells)
            if kept is not None:
                writer.writerow(kept)
    return target / "history.csv"


def test_a_history_csv_needs_no_options(wls_run, tmp_path, capsys):
    # Its default column names were not history.csv's: "missing column(s) ['time', 'p', ...]".
    text, estimates = identified(capsys, wls_run / "history.csv", tmp_path / "out")
    assert "method wls: 50 updates, 0 skipped, of 50 pairs scheduled (one in 2 of the 100 samples, T = 0.2 s)" in text
    assert f"data: {wls_run / 'history.csv'}, the history.csv of the run in {wls_run}; units rad" in text
    assert f"known rows (r, phi) from {wls_run / 'config.toml'}: its start model (the trim model)" in text
    assert "start: 0.5 x the start model's unknowns, uninformed" in text
    assert estimates["method"] == "wls" and estimates["options"]["ell"] == 2
    np.testing.assert_allclose(estimates["options"]["noise_std"], np.radians([2.0, 1.0, 0.5, 1.0]))


def test_wls_reproduces_its_runs_final_estimates(wls_run, tmp_path, capsys):
    header, written = read_history(wls_run)
    text, estimates = identified(capsys, wls_run / "history.csv", tmp_path / "as_written")
    final_written = written[-1, [header.index(name) for name in estimates["names"]]]
    # history.csv keeps every digit (it kept 9 once, which moved a14 by 6e-8 of itself)
    np.testing.assert_allclose(estimates["values"], final_written, rtol=1e-9, atol=0)
    assert "the run's own final estimates (history.csv's last row, as written): largest relative difference" in text
    # The same run with every digit kept: reproduced to 1e-9.
    _, result, _ = fly_in_process(Scenario.load(wls_run / "config.toml"))
    np.testing.assert_allclose(result.history, written, rtol=1e-8, atol=1e-12)       # (the same run)
    _, full = identified(capsys, write_run_folder(tmp_path / "full", result), tmp_path / "full_out")
    np.testing.assert_allclose(full["values"], result.final_estimate.q, rtol=1e-9, atol=0)


@pytest.mark.parametrize("method", ["ekf", "decoupled"])
def test_the_filtering_methods_reproduce_their_runs(method, tmp_path, capsys):
    # They identify every sample in the loop, and so here (the schedule comes from config.toml).
    _, result, _ = fly_in_process(Scenario().replace(flight=SHORT_LINEAR, estimator={"method": method}))
    _, estimates = identified(capsys, write_run_folder(tmp_path / "run", result), tmp_path / "out")
    assert estimates["pairs"]["scheduled"] == estimates["pairs"]["absorbed"] == 100
    np.testing.assert_allclose(estimates["values"], result.final_estimate.q, rtol=1e-9, atol=0)


@pytest.mark.parametrize("method", ["wls", "ekf"])
def test_pairs_the_runs_monitor_refused_are_skipped(method, tmp_path, capsys):
    # history.csv holds the outliers the gate rejected; the run's identifier never saw them.
    scenario = Scenario().replace(flight=SHORT_LINEAR, estimator={"method": method}, faults={"outlier_rate": 0.05})
    _, result, _ = fly_in_process(scenario)
    assert result.counts.rejected_measurements > 0
    text, estimates = identified(capsys, write_run_folder(tmp_path / "run", result), tmp_path / "out")
    assert estimates["pairs"]["skipped_refused"] == result.counts.skipped_samples > 0
    assert "the run's own identifier refused (its monitor had rejected a sample)" in text
    np.testing.assert_allclose(estimates["values"], result.final_estimate.q, rtol=1e-9, atol=0)


def test_mv_differs_from_its_run_by_the_closed_loop_cross_covariance_alone(tmp_path, capsys):
    # The loop gives MV E{u(k) eta(k)^T} of its feedback (docs/closed_loop_bias.md); a file does not
    # hold it. Given it back, the library reproduces the run; without it, the estimates differ.
    loop, result, given = fly_in_process(Scenario().replace(flight=SHORT_LINEAR, estimator={"method": "mv"}),
                                         capture_cross_covariance=True)
    text, estimates = identified(capsys, write_run_folder(tmp_path / "run", result), tmp_path / "out")
    assert "recorded data do not carry it" in text
    difference = np.abs(np.array(estimates["values"]) - result.final_estimate.q) / np.abs(result.final_estimate.q)
    assert difference.max() > 0.1 and np.median(difference) > 0.005      # (0.71 on a14, 1.5 % median, at seed 0)
    columns, history = result.columns, result.history
    y = history[:, [columns.index(f"measured_{s}") for s in result.truth.state_names]]
    u = history[1:, [columns.index(f"input_{i}") for i in result.truth.input_names]]
    ell = loop.parts.identifier.ell
    cross = np.full((len(u), len(result.truth.input_names), len(result.truth.state_names)), np.nan)
    for j, covariance in enumerate(given):                 # the j-th identification: the pair from (j + 1) ell - 1
        cross[(j + 1) * ell - 1] = covariance
    start = loop.parts.initial_estimate
    common = {"method": "mv", "noise_std": result.scenario.noise_model_std_si, "q0": start.q, "P0": start.P, "ell": ell,
              "first_pair": ell - 1}
    replayed = identify(y, u, result.structure, input_noise_cross_covariance=cross, **common)
    np.testing.assert_allclose(replayed.estimate.q, result.final_estimate.q, rtol=1e-9, atol=0)
    np.testing.assert_allclose(estimates["values"], identify(y, u, result.structure, **common).estimate.q,
                               rtol=1e-12, atol=0)
    # With the paper's correction only (no closed-loop term) the run is reproduced, and nothing is said.
    paper = Scenario().replace(flight=SHORT_LINEAR, estimator={"method": "mv",
                                                               "options": {"closed_loop_correction": False}})
    _, result, _ = fly_in_process(paper)
    text, estimates = identified(capsys, write_run_folder(tmp_path / "paper", result), tmp_path / "paper_out")
    assert "recorded data do not carry it" not in text
    np.testing.assert_allclose(estimates["values"], result.final_estimate.q, rtol=1e-9, atol=0)


@pytest.mark.parametrize(("first_missing", "across"), [(40, 6), (41, 5)])
def test_a_gap_skips_exactly_the_pairs_across_it(wls_run, tmp_path, capsys, first_missing, across):
    # Ten rows removed (a 2 s gap) were bridged as ten 0.2 s pairs. The run identifies at the even
    # samples k, on the pairs (k - 1, k): those with k in first_missing .. first_missing + 10 touch the gap.
    missing = range(first_missing, first_missing + 10)
    assert across == sum(1 for k in range(first_missing, first_missing + 11) if k % 2 == 0)
    gap = copy_run(wls_run, tmp_path / "gap", keep_row=lambda row, cells: None if row in missing else cells)
    text, estimates = identified(capsys, gap, tmp_path / "gap_out")
    assert estimates["pairs"] == {"scheduled": 50, "absorbed": 50 - across, "skipped_missing_value": 0,
                                  "skipped_across_gaps": across, "skipped_refused": 0}
    assert (f"skipped: {across} across 1 gap(s) in the record ({0.2 * (first_missing - 1):g}-"
            f"{0.2 * (first_missing + 10):g} s)") in text
    # The same as those samples missing from rows kept (NaN): nothing bridged, nothing else lost.
    header = read_history(wls_run)[0]
    measured = [header.index(f"measured_{s}") for s in ("p", "r", "beta", "phi")]
    holed = copy_run(wls_run, tmp_path / "nan", keep_row=lambda row, cells: [
        "nan" if row in missing and i in measured else cell for i, cell in enumerate(cells)])
    _, with_nan = identified(capsys, holed, tmp_path / "nan_out")
    assert with_nan["pairs"]["skipped_missing_value"] == across
    np.testing.assert_array_equal(estimates["values"], with_nan["values"])


def test_an_irregular_history_is_an_error_naming_its_rows(wls_run, tmp_path, capsys):
    shifted = copy_run(wls_run, tmp_path / "irregular", keep_row=lambda row, cells: (
        [f"{float(cells[0]) + 0.05:.9g}", *cells[1:]] if row == 30 else cells))
    assert main(["identify", "--csv", str(shifted)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{shifted}, line 32 (6.05): not on the sample grid 0 + k T, T = 0.2; expected regular sampling" in err
    assert main(["identify", "--csv", str(wls_run / "history.csv"), "--units", "deg"]) == 2
    assert "is flightid's history.csv, which is in rad and rad/s" in capsys.readouterr().err


def test_the_known_rows_and_the_start_come_from_the_runs_config(tmp_path, capsys):
    # Without --theta0-json the known rows were zeros; here the run identifies the p and r rows from
    # a start model whose beta and phi rows are not the trim model's.
    truth = build_truth_model()
    model = truth.to_dict()
    model["A"] = (truth.A * np.array([[1.0], [1.0], [1.03], [0.98]])).tolist()
    start = tmp_path / "start.json"
    start.write_text(json.dumps(model))
    _, result, _ = fly_in_process(Scenario().replace(flight=SHORT_LINEAR, estimator={
        "method": "wls", "rows": ("p", "r"), "start": str(start)}))
    run = tmp_path / "run"
    text, estimates = identified(capsys, write_run_folder(run, result), tmp_path / "out")
    assert f"known rows (beta, phi) from {run / 'config.toml'}: its start model ({start})" in text
    assert estimates["names"] == ["a11", "a12", "a13", "a14", "b11", "b12", "a21", "a22", "a23", "a24", "b21", "b22"]
    np.testing.assert_array_equal(np.array(estimates["theta"])[2:, :4], np.array(model["A"])[2:])
    np.testing.assert_array_equal(np.array(estimates["theta"])[2:, 4:], truth.B[2:])
    np.testing.assert_allclose(estimates["values"], result.final_estimate.q, rtol=1e-9, atol=0)


def test_out_holds_the_estimates_and_the_bound_and_is_never_overwritten(wls_run, tmp_path, capsys, draw_figure):
    out = tmp_path / "out"
    _, estimates = identified(capsys, wls_run / "history.csv", out)
    assert sorted(p.name for p in out.iterdir()) == ["estimates.json", "estimates.png"]
    assert (out / "estimates.png").stat().st_size > 10_000
    assert len(estimates["values"]) == len(estimates["std"]) == len(estimates["names"]) == 12
    # The bound of the pairs absorbed, from history.csv's true states: the run's own (evaluation.py).
    parameters = json.loads((wls_run / "summary.json").read_text())["parameters"]
    np.testing.assert_allclose(estimates["equation_error_bound_std"], parameters["bound_std"], rtol=1e-5)
    np.testing.assert_allclose(estimates["reachable"], parameters["reachable"], rtol=1e-5)
    for target in (out, out / "estimates.json"):
        assert main(["identify", "--csv", str(wls_run / "history.csv"), "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"--out {target}: " in err and "expected a new or empty folder" in err
    assert sorted(p.name for p in out.iterdir()) == ["estimates.json", "estimates.png"]
