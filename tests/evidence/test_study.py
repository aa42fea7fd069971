"""``flightid study``: the Monte Carlo report, on a small campaign."""

import numpy as np
import pytest

from flightid.aircraft import build_truth_model
from flightid.cli import main
from flightid.errors import InputError
from flightid.evidence.campaign import ResultsTable
from flightid.evidence.closed_loop_study import cell_figures, closed_loop_report, median_difference_interval
from flightid.evidence.evaluation import evaluation_of
from flightid.evidence.study import StudyConfig, open_loop_flight, run_study


@pytest.fixture(scope="module")
def truth():
    return build_truth_model()


def test_open_loop_flight_is_bounded_and_excites_both_surfaces(truth):
    x, u = open_loop_flight(truth, StudyConfig(duration_s=300.0))
    assert x.shape == (1501, 4) and u.shape == (1500, 2)
    assert np.max(np.abs(x[:, 3])) < np.radians(60)  # the bank hold keeps the spiral in check
    assert np.std(u[:, 0]) > 0 and np.std(u[:, 1]) > 0


def test_serial_and_pooled_runs_agree(truth):
    config = StudyConfig(runs=3, duration_s=20.0, horizons_s=(10.0, 20.0), noise_scales=(1.0,),
                         variants=("mv", "wls"), workers=1)
    serial = run_study(truth, config)
    pooled = run_study(truth, StudyConfig(**{**config.__dict__, "workers": 2}))
    np.testing.assert_array_equal(serial.q[1.0]["mv"], pooled.q[1.0]["mv"])
    assert serial.q[1.0]["mv"].shape == (3, 2, 12)


def test_statistics_are_those_of_the_runs(truth):
    # (The estimators' bias reduction itself is tested in tests/identification/test_ident_statistics.py.)
    config = StudyConfig(runs=5, duration_s=20.0, horizons_s=(10.0, 20.0), noise_scales=(1.0,),
                         variants=("mv", "wls"), workers=1)
    result = run_study(truth, config)
    q = result.q[1.0]["mv"]                                   # (runs, horizons, p)
    stats = result.statistics(1.0, "mv")
    np.testing.assert_allclose(stats["bias"], (q - result.true).mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(stats["std"], q.std(axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(stats["rmse"], np.sqrt(((q - result.true) ** 2).mean(axis=0)), rtol=1e-12)
    np.testing.assert_allclose(stats["bias_in_standard_errors"], stats["bias"] / (stats["std"] / np.sqrt(5)))
    np.testing.assert_allclose(stats["scatter_ratio"], stats["std"] / result.predicted_std[1.0]["mv"].mean(axis=0))
    assert not np.allclose(q[:, 0], q[:, 1])                  # the two horizons are two moments
    # the bound of each identification period: information only grows with the horizon, and
    # every second pair (MV's ell = 2) carries less than every pair
    bound_every, bound_second = result.bound[1.0][1], result.bound[1.0][2]
    assert np.all(bound_every[1] < bound_every[0]) and np.all(bound_second[1] < bound_second[0])
    assert np.all(bound_every < bound_second)


def test_study_command_writes_report_and_plots(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["study", "--runs", "4", "--duration", "20", "--horizons", "10,20", "--noise-scales", "1",
                 "--estimator", "mv,wls,ekf", "--out", str(out)]) == 0
    report = (out / "study.md").read_text()
    assert "most accurate on" in report and "bias in standard errors" in report and "slope" in report
    for name in ("statistics.csv", "study.json", "mse_vs_updates.png", "bias_reduction.png", "rmse_vs_noise.png"):
        assert (out / name).stat().st_size > 100
    lines = (out / "statistics.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * 3 * 12  # header + horizons x methods x parameters
    assert "bound, ell = 1 | bound, ell = 2" in report and lines[0].endswith(",bound_std")


@pytest.mark.parametrize("argv, message", [
    (["study", "--runs", "1"], "runs = 1"),
    (["study", "--estimator", "mv,magic"], "--estimator: unknown magic"),
    (["study", "--horizons", "20,999"], "horizons [999.0]"),
    (["study", "--noise-scales", "a,b"], "--noise-scales 'a,b'"),
    (["study", "--runs", "0"], "runs = 0"),
    (["study", "--estimator", "mv_paper"], "not open-loop variants"),
    (["study", "--estimator", "mv,mv_prior"], "not open-loop variants"),
    (["study", "--closed-loop", "--runs", "0"], "runs = 0"),
    (["study", "--closed-loop", "--duration", "10"], "expected at least 20 s"),
    (["study", "--closed-loop", "--noise-scales", "1"], "--noise-scales is an option of the open-loop study"),
    (["study", "--closed-loop", "--initial-fraction", "nan"], "estimator.initial_fraction must be a finite number"),
    (["study", "--initial-fraction", "inf"], "initial_fraction = inf"),
])
def test_study_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_config_rejects_unknown_variant():
    with pytest.raises(InputError):
        StudyConfig(variants=("nope",)).check()


def test_closed_loop_study_writes_its_report_and_counts_every_cell(tmp_path, capsys):
    out = tmp_path / "closed"
    assert main(["study", "--closed-loop", "--runs", "2", "--duration", "20", "--plants", "linear",
                 "--excitations", "none,multisine", "--estimator", "mv,wls", "--workers", "1",
                 "--out", str(out)]) == 0
    report = (out / "closed_loop.md").read_text()
    assert "worst error / bound at 20 s" in report and "## MV against its targets" in report
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 1 * 2 * 2                       # seeds x plants x excitations x estimators
    assert "| linear | multisine | mv | 2 (2) |" in report
    assert "starts at 50 % of its trim value" in report and "## Bias or scatter" in report
    assert report.count("## What the surfaces move on their own") == 1
    table = report.split("## What the surfaces move on their own")[1].split("\n## ")[0]

    def rudder_commanded(excitation):                  # the table's last column but one, percent
        line = next(line for line in table.splitlines() if line.startswith(f"| linear | {excitation} | mv |"))
        return float(line.removesuffix(" |").split(" | ")[-2].removesuffix(" %"))

    assert rudder_commanded("none") < 20 < 50 < rudder_commanded("multisine")


def test_the_closed_loop_study_starts_where_it_is_told(tmp_path, capsys):
    def first_row(fraction):
        out = tmp_path / f"start{fraction}"
        assert main(["study", "--closed-loop", "--runs", "2", "--duration", "20", "--plants", "linear",
                     "--excitations", "none", "--estimator", "mv", "--workers", "1", "--initial-fraction",
                     str(fraction), "--out", str(out)]) == 0
        assert f"starts at {100 * fraction:g} % of its trim value" in (out / "closed_loop.md").read_text()
        return (out / "results.csv").read_text().splitlines()

    half, truth = first_row(0.5), first_row(1.0)
    assert half[0] == truth[0] and half[1] != truth[1]          # same columns, another flight


def test_the_median_difference_interval_decides_only_what_the_seeds_decide():
    rng = np.random.default_rng(5)
    same = median_difference_interval(rng.normal(1.2, 0.4, 100), rng.normal(1.2, 0.4, 100))
    apart = median_difference_interval(rng.normal(0.04, 0.01, 100), rng.normal(0.11, 0.01, 100))
    assert same[0] < 0 < same[1] and same[1] - same[0] < 0.5       # about 2 x 1.96 x 1.25 x 0.4 / 10 wide
    assert -0.08 < apart[0] < apart[1] < -0.06
    failing = median_difference_interval(np.r_[rng.normal(1.0, 0.1, 60), np.full(40, np.inf)],
                                         rng.normal(1.0, 0.1, 100))
    assert failing[0] > 0                     # 40 departures move MV's median up: a failure counts
    a, b = rng.normal(1.2, 0.4, 100), rng.normal(1.0, 0.4, 100)
    assert median_difference_interval(a, b) == median_difference_interval(a[::-1], rng.permutation(b))


def test_the_signed_error_tells_a_bias_from_scatter():
    # WLS in the unexcited loop: a33 near zero in every seed (a bias); MV: centred, wide (scatter).
    def rows(errors):
        return [{"completed": "1", "final_a33": str(0.47 * (1 + e)), "reachable_a33": "0.47",
                 "sensitive_parameters": "a33"} for e in errors]

    biased = cell_figures(rows([-1.05, -1.0, -0.98, -1.02, -1.01]))["signed_error"]["a33"]
    scattered = cell_figures(rows([-0.9, -0.4, 0.05, 0.5, 0.9]))["signed_error"]["a33"]
    np.testing.assert_allclose(biased, [-1.02, -1.01, -1.0])            # quartiles: 25th, median, 75th
    np.testing.assert_allclose(scattered, [-0.4, 0.05, 0.5])
    departed = rows([0.0, 5.0]) + [{"completed": "0", "final_a33": "40", "reachable_a33": "0.47",
                                    "sensitive_parameters": "a33"}]
    assert cell_figures(departed)["signed_error"]["a33"][1] == pytest.approx(2.5)   # completed runs only


def test_a_cell_whose_every_run_departed_is_failed_not_empty():
    # (with every run failed the medians read NaN, printed "-": as if nothing had been flown)
    rows = [{"completed": "0", "tracking_ratio": "0.2", "median_scaled_error": "0.1",
             "worst_sensitive_error_at_20s": "0.3", "worst_sensitive_bound_at_20s": "0.1",
             "sensitive_within_10pct_at_20s": "0", "relative_error_vs_reachable_a11_at_20s": "0.05",
             "reachable_a11": "0.4", "error_over_bound_a11": "2.0", "sensitive_parameters": "a11"} for _ in range(3)]
    figures = cell_figures(rows)
    assert figures["worst_error_at_20s"] == figures["median_scaled_error"] == np.inf
    assert figures["median_error_over_bound"] == np.inf
    assert figures["within"]["a11"][20.0] == 0.0 and figures["all_within_at_20s"] == 0.0
    assert figures["worst_bound_at_20s"] == pytest.approx(0.1)      # a bound is no failure


def test_a_study_whose_every_run_departed_reports_the_failures(tmp_path):
    # (the A320 left the envelope in 199 of 200 runs: the report had no checkpoint left and raised)
    table = ResultsTable(tmp_path / "results.csv")
    for seed in range(3):
        table.append({"task": str(seed), "plant": "jsbsim", "excitation": "multisine", "estimator": "ekf",
                      "completed": "0", "tracking_ratio": "0.2", "median_scaled_error": "0.1",
                      "worst_sensitive_error_at_20s": "0.3", "worst_sensitive_bound_at_20s": "0.1",
                      "sensitive_within_10pct_at_20s": "0", "sensitive_parameters": "a11", "reachable_a11": "0.4",
                      "relative_error_vs_reachable_a11_at_20s": "0.05", "error_over_bound_a11": "2.0",
                      "final_a11": "0.3", "relative_bound_a11_at_20s": "0.1"})
    table.close()
    report, _ = closed_loop_report(ResultsTable(tmp_path / "results.csv"), title="departed", initial_fraction=0.5)
    assert "| jsbsim | multisine | ekf | 3 (0) | failed / 10 % |" in report


def test_the_closed_loop_term_stops_mvs_drift_without_excitation(truth):
    # docs/closed_loop_bias.md: with the paper's input the correction of eq. (21) as printed drives
    # MV away in the loop (its error grows with time); with the loop's input-noise term it does not.
    from flightid.testbed.loop import run_scenario
    from flightid.testbed.scenario import Scenario

    def worst(seed, options):
        scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 120.0, "seed": seed},
                                      excitation={"kind": "none"}, estimator={"method": "mv", "options": options})
        scored = evaluation_of(run_scenario(scenario, truth=truth))
        return scored.worst_sensitive(scored.relative_error())[-1]

    seeds = range(5)
    paper = np.median([worst(s, {"closed_loop_correction": False}) for s in seeds])
    extended = np.median([worst(s, {}) for s in seeds])
    assert paper > 3.0 * extended, (paper, extended)
