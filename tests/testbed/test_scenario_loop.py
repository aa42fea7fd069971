"""Scenario files, loop timing, run folders and the fly command's bad-input handling."""

import json

import numpy as np
import pytest

from flightid.cli import main
from flightid.errors import InputError
from flightid.evidence.evaluation import evaluation_of, scored_summary
from flightid.testbed.loop import run_scenario
from flightid.testbed.scenario import Scenario


@pytest.fixture(scope="module")
def truth():
    from flightid.aircraft import build_truth_model

    return build_truth_model()


def test_scenario_toml_round_trip(tmp_path):
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 12.5, "seed": 7},
                                  estimator={"method": "wls", "options": {"forgetting": 0.999}},
                                  noise={"scale": 0.5})
    loaded = Scenario.load(scenario.save(tmp_path / "config.toml"))
    assert loaded == scenario
    assert Scenario.load(Scenario().save(tmp_path / "default.toml")) == Scenario()


@pytest.mark.parametrize(
    "text, message",
    [
        ("[flight\nplant = 1", "not valid TOML"),
        ("[flight]\nplant = 'glider'", "flight.plant = 'glider'"),
        ("[flight]\nduration_s = -5.0", "flight.duration_s = -5.0; expected a number > 0"),
        ("[flight]\nspeed = 3", "flight.speed: unknown key"),
        ("[estimator]\nmethod = 'magic'", "estimator.method = 'magic'"),
        ("[noise]\nstd = [1, 2]", "noise.std"),
        ("[wings]\nx = 1", "unknown table [wings]"),
        ("[timing]\ndt_s = 'fast'", "timing.dt_s = 'fast'; expected a number"),
    ],
)
def test_malformed_scenario_names_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as error:
        Scenario.load(path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_loop_timing_counts(truth):
    # 10 s at T = 0.2 s: 51 samples, an identification every 2 samples (25: the paper's schedule for
    # MV), gains at start and every 5 samples (1 + 10).
    result = run_scenario(Scenario().replace(flight={"plant": "linear", "duration_s": 10.0},
                                             estimator={"method": "mv"}), truth=truth)
    assert result.completed
    assert result.counts.samples == 51
    assert result.counts.identifications == 25
    assert result.counts.adaptations == 11
    np.testing.assert_allclose(np.diff(result.column("time_s")), 0.2, atol=1e-12)
    # Parameters change at every identification sample (every other one) and only there.
    a11 = result.column("a11")
    changed = np.flatnonzero(np.diff(a11) != 0) + 1
    assert changed.tolist() == list(range(2, 51, 2))


@pytest.mark.parametrize("method", ["ekf", "decoupled"])
def test_the_filtering_methods_identify_every_sample(truth, method):
    # they carry a state estimate from pair to pair: thinned pairs would restart it every time
    result = run_scenario(Scenario().replace(flight={"plant": "linear", "duration_s": 4.0},
                                             estimator={"method": method}), truth=truth)
    assert result.counts.identifications == 20


def test_mv_on_linear_plant_tracks_the_reference_model(truth):
    # The target: below 20 % of the model's roll-rate RMS after 15 s at the default noise.
    result = run_scenario(Scenario().replace(flight={"plant": "linear"}, estimator={"method": "mv"}), truth=truth)
    tracking = result.summary()["tracking"]
    assert tracking["relative_rms_error_after_15s"] < 0.2


def test_same_seed_same_noise_and_result(truth):
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 6.0, "seed": 3})
    first, second = run_scenario(scenario, truth=truth), run_scenario(scenario, truth=truth)
    np.testing.assert_array_equal(first.history, second.history)
    other = run_scenario(scenario.replace(flight={"seed": 4}), truth=truth)
    assert not np.array_equal(first.column("measured_p"), other.column("measured_p"))


def test_fly_writes_a_rerunnable_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fly", "--plant", "linear", "--duration", "8", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "roll-rate tracking after 15 s" in printed and "a11" in printed
    summary = json.loads((out / "summary.json").read_text())
    for key in ("estimator", "plant", "duration_s", "seed", "parameters", "tracking", "saturation_fraction"):
        assert key in summary
    assert summary["completed"] is True and summary["plant"] == "linear"
    assert set(summary["parameters"]) >= {"names", "true", "final", "relative_error"}
    assert set(summary["tracking"]) >= {"rms_error_after_15s", "model_rms"}
    history = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    assert len(history) == 41 and "a11" in history.dtype.names and "model_p" in history.dtype.names
    for figure in ("parameters.png", "roll_rate.png"):
        assert (out / figure).stat().st_size > 10_000
    # config.toml re-runs the same flight.
    again = tmp_path / "again"
    assert main(["fly", "--config", str(out / "config.toml"), "--out", str(again)]) == 0
    rerun = np.genfromtxt(again / "history.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(rerun["a11"], history["a11"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["fly", "--estimator", "magic"], "--estimator: unknown magic"),
        (["fly", "--duration", "-5"], "--duration -5.0"),
    ],
)
def test_fly_bad_options_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        code = main(argv)
        raise SystemExit(code)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_fly_malformed_config_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[flight]\nduration_s = 'long'\n")
    assert main(["fly", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "duration_s" in err


def test_compare_runs_every_estimator_on_one_noise_draw(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "--plant", "linear", "--duration", "6", "--estimator", "mv,wls", "--out", str(out)]) == 0
    table = (out / "comparison.md").read_text()
    assert "most accurate on" in table and "| a11 |" in table
    mv = np.genfromtxt(out / "mv" / "history.csv", delimiter=",", names=True)
    wls = np.genfromtxt(out / "wls" / "history.csv", delimiter=",", names=True)
    # The same noise draw: the first measurement (before any control difference) is identical.
    assert mv["measured_p"][0] == wls["measured_p"][0]


@pytest.mark.jsbsim
def test_jsbsim_loop_stays_bounded_and_tracks(truth):
    result = run_scenario(Scenario().replace(flight={"duration_s": 40.0}), truth=truth)
    assert result.completed, result.end_reason
    assert result.summary()["tracking"]["relative_rms_error_after_15s"] < 0.2
    assert np.max(np.abs(result.column("true_phi"))) < np.radians(60)


@pytest.mark.jsbsim
def test_reversal_guard_keeps_a_starved_loop_in_the_envelope(truth):
    # Seed 60 with the paper's input: MV's rudder-to-sideslip estimate turns negative at 4 s; a
    # design on it drove the rudder into its stop and the F-16 past 80 deg of bank at 11.6 s.
    starved = Scenario().replace(flight={"seed": 60, "duration_s": 20.0}, excitation={"kind": "none"},
                                 estimator={"method": "mv"})
    guarded = run_scenario(starved.replace(monitor={"reversal_guard": True}), truth=truth)
    assert guarded.completed, guarded.end_reason
    assert guarded.counts.kept_previous_gains > 0
    assert "lost the sign" in guarded.events[0].text
    unguarded = run_scenario(starved, truth=truth)                  # the default: the paper's loop
    assert not unguarded.completed and "left the envelope" in unguarded.end_reason


def test_an_excitation_until_identified_stops_once_the_bounds_are_met(truth):
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 120.0},
                                  excitation={"until_identified": True, "target_relative_std": 0.15})
    result = run_scenario(scenario, truth=truth)
    stops = [e for e in result.events if e.text.startswith("identified:")]
    assert len(stops) == 1 and 5.0 < stops[0].time_s < 120.0, result.events
    time_s, rudder = result.column("time_s"), result.column("excitation_rudder")
    assert np.all(rudder[time_s > stops[0].time_s + 0.3] == 0.0) and np.any(rudder[time_s < stops[0].time_s] != 0)
    # the run's own scoring (true regressors) agrees that the data now meet the target
    scored = evaluation_of(result)
    assert np.all(scored.relative_bound[-1][scored.sensitive] < 0.15)


def test_a_run_is_scored_against_the_truth_on_the_linear_plant(truth):
    # On the linear plant the reachable model is the truth model; the scale-aware error is the
    # error times its regressor's RMS over the RMS step of its row, by hand.
    result = run_scenario(Scenario().replace(flight={"plant": "linear", "duration_s": 40.0}), truth=truth)
    scored = evaluation_of(result)
    np.testing.assert_allclose(scored.reachable[-1], result.true_parameters, rtol=0, atol=1e-9)
    assert list(scored.times_s) == [20.0, 40.0]
    identified = np.flatnonzero(result.column("identified") > 0)
    states = [result.column(f"true_{s}") for s in truth.state_names]
    inputs = [result.column(f"control_{i}") for i in truth.input_names]
    phi = np.column_stack(states + inputs)[identified - 1]
    steps = np.column_stack(states)[identified] - phi[:, :4]
    s = result.structure
    scale = np.sqrt(np.mean(steps**2, axis=0))[s.rows] / np.sqrt(np.mean(phi**2, axis=0))[s.cols]
    np.testing.assert_allclose(scored.scaled_error[-1], np.abs(scored.estimate[-1] - scored.reachable[-1]) / scale,
                               rtol=1e-9)
    summary = scored_summary(result)
    assert summary["parameters"]["bound_std"] == pytest.approx(list(scored.bound_std[-1]))
    assert all(0 < b < np.inf for b in summary["parameters"]["bound_std"])
    # a second flight needs a second loop (the first one's plant has flown)
    from flightid.testbed.loop import ClosedLoop

    loop = ClosedLoop(Scenario().replace(flight={"plant": "linear", "duration_s": 1.0}), truth=truth)
    loop.run()
    with pytest.raises(InputError, match="has flown"):
        loop.run()


def test_own_motion_shares_are_the_variance_fractions_by_construction():
    from flightid.evidence.evaluation import input_own_motion

    # Exactly orthogonal zero-mean signals (QR): the state, a command, the filter's error and the
    # rest; the shares are then the squared weights' fractions to rounding. A fixed surface has none.
    basis = np.linalg.qr(np.column_stack([np.ones(200), np.random.default_rng(3).normal(size=(200, 6))]))[0][:, 1:]
    state, command, filter_error, rest = basis[:, :2], basis[:, 2:3], basis[:, 3:5], basis[:, 5]
    moving = state @ [3.0, -1.0] + 2.0 * command[:, 0] + filter_error @ [1.0, 2.0] + 1.0 * rest + 0.7
    u = np.column_stack([moving, np.full(200, 0.25)])
    shares = input_own_motion(u, state=state, commands=command, filter_error=filter_error)
    np.testing.assert_allclose(shares, [[10 / 20, 0], [4 / 20, 0], [5 / 20, 0]], atol=1e-12)


def test_without_excitation_the_rudders_own_motion_is_mostly_noise_fed_back(truth):
    # The paper's inputs move the aileron only: of what the state does not explain of the rudder,
    # the commands explain little and the noise fed back most; the multisine commands most of it.
    def shares(kind):
        scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 300.0}, excitation={"kind": kind})
        scored = evaluation_of(run_scenario(scenario, truth=truth))
        return scored.input_independent_share, scored.input_commanded_share, scored.input_fed_back_share

    (own, commanded, fed_back), (_, commanded_excited, _) = shares("none"), shares("multisine")
    assert commanded[1] < 0.05 and fed_back[1] > 0.5 * (own[1] - commanded[1])     # rudder: noise, not commands
    assert commanded_excited[1] > 0.6                                                # rudder: the multisine
    assert commanded[0] > 0.2 and commanded_excited[0] > 0.2                         # aileron: the pilot's wave
    assert np.all(commanded + fed_back <= own + 1e-12) and np.all(own <= 1)


@pytest.mark.parametrize("method", ["mv", "wls", "ekf"])
def test_a_noise_free_flight_identifies_the_truth_exactly(method):
    # The filters assume a noise floor of 1e-6 (rad, rad/s) when there is no noise; at 1e-9 their
    # covariances lost definiteness in rounding and every run ended in estimator faults.
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 30.0}, noise={"scale": 0.0},
                                  estimator={"method": method})
    result = run_scenario(scenario)
    assert result.completed and result.counts.estimator_resets == 0
    np.testing.assert_allclose(result.final_parameters, result.true_parameters, rtol=1e-6, atol=1e-8)
    assert np.all(evaluation_of(result).bound_std[-1] < 1e-4)
