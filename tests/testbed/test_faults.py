"""Faults in flight: each fault type, detection and reaction, clean ends, the fault table."""


import numpy as np
import pytest

from flightid.cli import main
from flightid.errors import InputError
from flightid.evidence.fault_report import FAULT_CASES, fault_cases
from flightid.testbed.faults import Faults
from flightid.testbed.loop import ClosedLoop, run_scenario
from flightid.testbed.scenario import Scenario


@pytest.fixture(scope="module")
def truth():
    from flightid.aircraft import build_truth_model

    return build_truth_model()


def fly(truth, duration=40.0, monitor=None, **faults):
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": duration}, faults=faults,
                                  monitor=monitor or {})
    return run_scenario(scenario, truth=truth)


def test_dropout_is_counted_and_skipped_not_absorbed(truth):
    result = fly(truth, dropout_state="p", dropout_start_s=20.0, dropout_end_s=25.0)
    assert result.completed
    assert result.counts.missing_measurements == 25          # 5 s at T = 0.2 s
    assert result.counts.skipped_samples >= 12               # every pair touching a missing sample
    t, p = result.column("time_s"), result.column("measured_p")
    assert np.all(np.isnan(p[(t >= 20) & (t < 25)])) and np.all(np.isfinite(result.final_parameters))


def test_outliers_are_rejected_by_the_gate(truth):
    gated = fly(truth, outlier_rate=0.02)
    open_loop_gate = fly(truth, outlier_rate=0.02, monitor={"gate_probability": 0.0})
    spikes = ClosedLoop(gated.scenario, truth=truth).parts.faults.spikes
    t = gated.column("time_s")
    spiked_after_gate = int(np.sum(np.any(spikes[: len(t)] != 0, axis=1) & (t >= 5.0)))
    assert spiked_after_gate > 10
    # Most spikes are caught; few clean samples are refused.
    assert 0.7 * spiked_after_gate <= gated.counts.rejected_measurements <= spiked_after_gate + 5
    assert open_loop_gate.counts.rejected_measurements == 0
    def relative(result):
        return np.mean(np.abs(result.final_parameters - result.true_parameters) / np.abs(result.true_parameters))

    assert relative(gated) < relative(open_loop_gate)


def test_stuck_sensor_is_detected_and_treated_as_missing(truth):
    result = fly(truth, stuck_state="r", stuck_start_s=20.0, stuck_end_s=30.0)
    t, r = result.column("time_s"), result.column("measured_r")
    window = (t >= 20) & (t < 30)
    assert np.ptp(r[window]) == 0.0 and np.ptp(r[(t >= 30) & (t < 40)]) > 0   # what the sensor said
    assert result.completed and result.counts.stuck_detections == 1
    found = [e.time_s for e in result.events if e.text.startswith("r sensor stuck at")]
    assert len(found) == 1 and 20.0 < found[0] <= 21.0                      # within a second
    assert any(29.9 < e.time_s < 30.5 and "moving again" in e.text for e in result.events)
    # While stuck the channel is missing: no identified pair holds it (an identification every 0.4 s
    # otherwise), and the summary counts it.
    identified = result.column("identified") > 0
    assert not identified[(t > found[0] + 0.2) & (t < 30.0)].any() and identified[(t > 31) & (t < 40)].any()
    assert result.summary()["counts"]["stuck_detections"] == 1
    assert result.counts.missing_measurements >= 40


def test_no_stuck_sensor_or_surface_is_found_in_a_fault_free_flight(truth):
    counts = fly(truth, duration=60.0).counts
    assert counts.stuck_detections == 0 and counts.stuck_surface_detections == 0


def test_a_stuck_rudder_is_detected_and_its_excitation_stopped(truth):
    stuck = fly(truth, duration=60.0, rudder_stuck_deg=5.0, rudder_stuck_time_s=30.0)
    t = stuck.column("time_s")
    found = [e for e in stuck.events if e.text.startswith("rudder stuck at 5 deg, away from its command")]
    assert stuck.completed and stuck.counts.stuck_surface_detections == 1 and len(found) == 1
    assert 30.0 < found[0].time_s <= 31.0 and found[0].text.endswith("its excitation stopped")
    after = t > found[0].time_s
    assert np.all(stuck.column("excitation_rudder")[after] == 0.0)
    assert np.any(stuck.column("excitation_rudder")[(t > 20) & (t < 30)] != 0.0)
    assert np.any(stuck.column("excitation_aileron")[after] != 0.0)      # the aileron still flies its share
    assert np.all(stuck.column("control_rudder")[t >= 30.0] == pytest.approx(np.radians(5.0)))


def test_the_stuck_surface_monitor_tells_a_stuck_surface_from_a_limited_or_lagging_one():
    from flightid.testbed.monitor import Monitor
    from flightid.testbed.scenario import Monitor as MonitorSettings

    def detections(commands, positions):
        monitor = Monitor(MonitorSettings(), n_states=4, dt=0.2, noise_std=np.ones(4), state_names=tuple("prbf"),
                          n_inputs=2)
        return [monitor.surfaces(command=np.array(c), position=np.array(x)).tolist()
                for c, x in zip(commands, positions, strict=True)]

    limit = np.radians(30.0)
    moving = [np.radians([1.0 * k, -0.5 * k]) for k in range(8)]
    assert detections([(limit, limit)] * 8, [(limit, limit)] * 8) == [[]] * 8       # held at its limit
    assert detections(moving, [m - np.radians(2.0) for m in moving]) == [[]] * 8    # lagging, moving
    held = [(m[0], np.radians(5.0)) for m in moving]
    found = detections(moving, held)                                                 # rudder held at 5 deg
    assert found[:3] == [[]] * 3 and found[3] == [1] and found[4:] == [[]] * 4      # once, after 3 repeats


def test_aileron_failure_is_detected_and_tracked(truth):
    result = fly(truth, duration=70.0, aileron_effectiveness=0.5, aileron_loss_time_s=30.0)
    assert result.completed and result.counts.change_detections >= 1
    j = list(result.parameter_names).index("b11")
    assert result.final_parameters[j] == pytest.approx(0.5 * result.true_parameters[j], rel=0.1)
    assert any("change suspected" in text for _, text in result.events)


def test_stuck_rudder_is_survived(truth):
    result = fly(truth, duration=60.0, rudder_stuck_deg=5.0, rudder_stuck_time_s=30.0)
    assert result.completed
    assert result.summary()["tracking"]["relative_rms_error_after_15s"] < 0.5


def test_estimator_faults_are_reset_and_too_many_end_the_run_cleanly(truth, monkeypatch):
    # Ungated spikes of 1e150 sigma overflow MV's arithmetic (a certain fault, not round-off's
    # luck): each failure is reset to the last good estimate; the run flies on until its reason.
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 60.0}, estimator={"method": "mv"},
                                  faults={"outlier_rate": 0.02, "outlier_size": 1e150},
                                  monitor={"gate_probability": 0.0})
    degenerate = run_scenario(scenario, truth=truth)
    assert degenerate.counts.estimator_resets >= 1
    first_fault = next(t for t, text in degenerate.events if "estimator fault" in text)
    assert degenerate.completed or degenerate.summary()["duration_s"] > first_fault
    assert len(degenerate.history) == degenerate.counts.samples > 0
    import flightid.testbed.loop as loop

    # With no reset allowed the first fault ends the run, with its reason.
    monkeypatch.setattr(loop, "MAX_ESTIMATOR_RESETS", 0)
    ended = run_scenario(scenario, truth=truth)
    assert not ended.completed and "more than 0 estimator faults" in ended.end_reason
    assert f"at t = {first_fault:.1f} s" in ended.end_reason
    assert len(ended.history) == ended.counts.samples > 0


@pytest.mark.jsbsim
def test_jsbsim_turbulence_changes_the_flight_and_is_survived():
    base = Scenario().replace(flight={"duration_s": 10.0})
    calm = run_scenario(base)
    rough = run_scenario(base.replace(faults={"turbulence_severity": 4}))
    assert rough.completed
    assert np.max(np.abs(rough.column("true_beta") - calm.column("true_beta"))) > np.radians(0.05)


@pytest.mark.jsbsim
def test_leaving_the_envelope_ends_the_jsbsim_plant_with_a_reason(truth):
    from flightid.testbed.plants import JSBSimPlant

    plant = JSBSimPlant(truth=truth)
    for _ in range(100):
        plant.step(surfaces_rad=np.array([0.375, 0.0]))
        if plant.end_reason:
            break
    assert plant.end_reason and "bank" in plant.end_reason


@pytest.mark.parametrize("faults, message", [
    ({"dropout_state": "q"}, "faults.dropout_state = 'q'; expected one of this flight's states: p, r, beta, phi"),
    ({"outlier_rate": 2.0}, "faults.outlier_rate"),
    ({"stuck_state": "p", "stuck_start_s": 5.0, "stuck_end_s": 1.0}, "before stuck_start_s"),
    ({"turbulence_severity": 9}, "turbulence_severity"),
])
def test_bad_fault_settings(faults, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Scenario().replace(faults=faults)


def test_fly_fault_option(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fly", "--plant", "linear", "--duration", "20", "--fault", "outlier_rate=0.05",
                 "--fault", "dropout_state=p", "--out", str(out)]) == 0
    assert "rejected" in capsys.readouterr().out
    assert Scenario.load(out / "config.toml").faults == Faults(outlier_rate=0.05, dropout_state="p")
    assert main(["fly", "--fault", "outlier_rate"]) == 2
    assert "--fault outlier_rate: expected KEY=VALUE" in capsys.readouterr().err


def test_fault_table_command(tmp_path, capsys):
    # The default plant, JSBSim: every case, the stuck sensor found.
    assert main(["faults", "--duration", "40", "--estimator", "mv", "--out", str(tmp_path)]) == 0
    table = (tmp_path / "faults.md").read_text()
    assert "aileron effectiveness 50 %" in table and "outliers" in table and "turbulence" in table
    rows = [line for line in table.splitlines()[2:] if line.startswith("| ")]
    assert len(rows) == len(FAULT_CASES) and all("| jsbsim | mv | yes |" in row for row in rows)
    def detections(row):                                                  # (stuck sensors, stuck surfaces)
        return tuple(cell.strip() for cell in row.rstrip(" |").split("|")[-2:])

    assert detections(next(row for row in rows if "sensor stuck 30-40 s" in row)) == ("1", "0")
    assert detections(next(row for row in rows if "rudder stuck" in row)) == ("0", "1")
    assert all(detections(row)[1] == "0" for row in rows if "rudder stuck" not in row)
    assert len(fault_cases("linear")) == len(FAULT_CASES) - 1            # no JSBSim turbulence there


def test_the_longitudinal_fault_table_faults_its_own_states_and_no_lateral_surface(tmp_path):
    from flightid.axes import LONGITUDINAL

    cases = fault_cases("linear", axis="longitudinal")
    states = {faults.get(key) for _, faults in cases for key in ("dropout_state", "stuck_state")} - {None}
    assert states <= {*LONGITUDINAL.states, "all"} and {"q", "alpha"} <= states
    assert not any("aileron" in key or "rudder" in key for _, faults in cases for key in faults)
    assert main(["faults", "--axis", "longitudinal", "--aircraft", "c172p", "--plant", "linear", "--duration", "40",
                 "--estimator", "ekf", "--out", str(tmp_path)]) == 0
    rows = [line for line in (tmp_path / "faults.md").read_text().splitlines()[2:] if line.startswith("| ")]
    assert len(rows) == len(cases) and all("| linear | ekf | yes |" in row for row in rows)
