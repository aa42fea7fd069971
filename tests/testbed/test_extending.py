"""A researcher's identifier and control law through every command, by module:Class and by entry
point (docs/extending.md, examples/flightid_example), and the names and lists every command takes."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from example_package import EXAMPLE, LAW, RLS, install_example

from flightid.cli import build_parser, main
from flightid.commands.linearize import validate_lists
from flightid.commands.options import estimators, scenario_from_args
from flightid.errors import InputError
from flightid.evidence.campaign import Task
from flightid.identification.structure import ParameterStructure
from flightid.testbed.loop import run_scenario
from flightid.testbed.parts import loop_parts, truth_for
from flightid.testbed.scenario import Scenario

LINEAR = ["--plant", "linear", "--excitation", "none"]


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """The example on sys.path and "installed" (its entry points found); the environment for a subprocess."""
    return install_example(monkeypatch, tmp_path / "site")


def final_parameters(summary_path) -> list[float]:
    return json.loads(summary_path.read_text())["parameters"]["final"]


def test_fly_takes_the_example_by_module_class_and_by_entry_point(installed, tmp_path, capsys):
    assert main(["fly", *LINEAR, "--duration", "5", "--estimator", RLS, "--controller", LAW,
                 "--out", str(tmp_path / "by_class")]) == 0
    assert main(["fly", *LINEAR, "--duration", "5", "--estimator", "rls_forgetting", "--controller", "fixed_gain",
                 "--out", str(tmp_path / "by_entry_point")]) == 0
    by_class, by_entry = (json.loads((tmp_path / name / "summary.json").read_text())
                          for name in ("by_class", "by_entry_point"))
    assert by_class["estimator"] == RLS and by_entry["estimator"] == "rls_forgetting"
    assert by_class["estimator_options"]["method"] == "rls_forgetting" and by_class["completed"]
    assert by_class["parameters"]["final"] == by_entry["parameters"]["final"]      # the same classes
    rerun = Scenario.load(tmp_path / "by_entry_point" / "config.toml")
    assert (rerun.estimator.method, rerun.controller.law) == ("rls_forgetting", "fixed_gain")
    assert "rls_forgetting on the linear plant" in capsys.readouterr().out


def test_the_fixed_gain_law_does_not_adapt(installed):
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 6.0},
                                  controller={"law": "fixed_gain", "options": {"error_scale_deg": [10, 5, 1, 10]}})
    result = run_scenario(scenario)
    assert result.completed and result.counts.kept_previous_gains == 0
    assert np.isfinite(result.column("control_aileron")).all()


def test_compare_flies_both_names_of_the_example_on_one_noise_draw(installed, tmp_path):
    out = tmp_path / "compare"
    assert main(["compare", *LINEAR, "--duration", "5", "--estimator", f"rls_forgetting,{RLS}",
                 "--out", str(out)]) == 0
    table = (out / "comparison.md").read_text()
    assert f"| rls_forgetting | {RLS} |" in table
    assert final_parameters(out / "rls_forgetting" / "summary.json") == final_parameters(out / RLS / "summary.json")


def test_campaign_runs_the_example_in_worker_processes(installed, tmp_path):
    out = tmp_path / "campaign"
    assert main(["campaign", *LINEAR, "--runs", "2", "--duration", "4", "--workers", "2",
                 "--estimator", f"rls_forgetting,{RLS}", "--out", str(out)]) == 0
    with open(out / "results.csv", newline="") as handle:
        rows = {row["task"]: row for row in csv.DictReader(handle)}
    assert len(rows) == 4 and all(row["completed"] == "1" for row in rows.values())
    for seed in (0, 1):
        entry, by_class = rows[f"s{seed}-rls_forgetting"], rows[f"s{seed}-{RLS}"]
        assert entry["final_a11"] == by_class["final_a11"]


def test_closed_loop_study_flies_the_example(installed, tmp_path):
    out = tmp_path / "study"
    assert main(["study", "--closed-loop", "--runs", "1", "--duration", "20", "--plants", "linear",
                 "--excitations", "none", "--estimator", f"rls_forgetting,{RLS}", "--workers", "1",
                 "--out", str(out)]) == 0
    report = (out / "closed_loop.md").read_text()
    assert "| linear | none | rls_forgetting | 1 (1) |" in report and f"| linear | none | {RLS} | 1 (1) |" in report


def test_open_loop_study_and_fault_table_take_every_name(installed, tmp_path):
    assert main(["study", "--runs", "2", "--duration", "10", "--noise-scales", "1", "--workers", "1",
                 "--estimator", "wls,mv_rw,rls_forgetting", "--out", str(tmp_path / "open")]) == 0
    assert "| wls | mv_rw | rls_forgetting |" in (tmp_path / "open" / "study.md").read_text()
    assert main(["faults", "--plant", "linear", "--duration", "4", "--estimator", f"mv_paper,{RLS}",
                 "--out", str(tmp_path / "faults")]) == 0
    rows = json.loads((tmp_path / "faults" / "faults.json").read_text())
    assert {row["estimator"] for row in rows} == {"mv_paper", RLS} and all(row["survived"] for row in rows)


def test_fly_takes_the_variants():
    for variant, key, value in (("mv_paper", "closed_loop_correction", False), ("mv_rw", "random_walk", True),
                                ("mv_nobr", "bias_reduction", False), ("ekf_oe", "method", "ekf")):
        args = build_parser().parse_args(["fly", *LINEAR, "--duration", "3", "--estimator", variant])
        scenario = scenario_from_args(args)
        assert scenario.estimator.method == variant
        result = run_scenario(scenario)
        assert result.completed and result.estimator_options[key] == value


def test_estimators_lists_built_ins_variants_entry_points_and_laws(installed, capsys):
    assert main(["estimators"]) == 0
    out = capsys.readouterr().out
    for line in ("  mv           built-in", "  mv_rw        variant", "  rls_forgetting entry point",
                 "options: forgetting=0.995, ell=None", "  fixed_gain       entry point",
                 "options: error_scale_deg=(10.0, 5.0, 2.0, 10.0)", "  model_following  built-in",
                 "options: state_weight=None, input_weight=None, condition_limit=100000000.0"):
        assert line in out, line
    assert "from flightid-example" in out
    assert main(["estimators", "rls_forgetting", "fixed_gain", RLS]) == 0
    detail = capsys.readouterr().out
    assert "forgetting = 0.995: Forgetting factor lambda in (0, 1]; 1 is ordinary least squares." in detail
    assert "error_scale_deg = (10.0, 5.0, 2.0, 10.0): The largest following errors taken as acceptable" in detail


def test_a_subprocess_finds_the_entry_points_and_refuses_bad_names_in_one_line(installed):
    listing = subprocess.run([sys.executable, "-m", "flightid.cli", "estimators"], env=installed,
                             capture_output=True, text=True)
    assert listing.returncode == 0 and "rls_forgetting entry point" in listing.stdout
    refused = subprocess.run([sys.executable, "-m", "flightid.cli", "fly", "--estimator", "rls_forgeting"],
                             env=installed, capture_output=True, text=True)
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "an entry point of group flightid.estimators (rls_forgetting)" \
        in refused.stderr


@pytest.mark.parametrize("argv, message", [
    (["fly", "--estimator", "nope"], "--estimator: unknown nope; expected a built-in (mv,"),
    (["compare", "--estimator", "mv,nope"], "--estimator: unknown nope"),
    (["campaign", "--estimator", "nomodule_xyz:Estimator"], "no module named 'nomodule_xyz'"),
    (["study", "--estimator", "flightid.errors:InputError"], "not a subclass; expected a subclass of"),
    (["study", "--closed-loop", "--estimator", "flightid.errors:Nope"], "module 'flightid.errors' has no 'Nope'"),
    (["faults", "--estimator", "nope"], "--estimator: unknown nope"),
    (["fly", "--controller", "nope"], "--controller: unknown control law 'nope'"),
    (["fly", "--controller", "nomodule_xyz:Law"], "no module named 'nomodule_xyz'"),
    (["estimators", "nope"], "'nope': no identifier or control law goes by that name"),
    (["validate", "--amplitudes-deg", "1,big"], "--amplitudes-deg '1,big': expected comma-separated numbers"),
])
def test_bad_names_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_law_that_breaks_its_promise_is_one_line(tmp_path, monkeypatch, capsys):
    (tmp_path / "broken_law.py").write_text(
        "class Law:\n"
        "    def __init__(self, *, reference):\n        pass\n"
        "    def adapt(self, *, A_hat, B_hat, previous=None):\n        return object()\n"
        "    def command(self, gains, **inputs):\n        return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["fly", *LINEAR, "--duration", "2", "--controller", "broken_law:Law", "--out",
                 str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "control law 'broken_law:Law': adapt returned a object without `feedback`" in err and err.count("\n") == 1


def test_scenario_controller_table_round_trips_and_defaults_stay_out_of_the_toml(installed, tmp_path):
    scenario = Scenario().replace(estimator={"method": "rls_forgetting", "options": {"forgetting": 0.99}},
                                  controller={"law": LAW, "options": {"error_scale_deg": [10.0, 5.0, 1.0, 10.0]}})
    assert Scenario.load(scenario.save(tmp_path / "custom.toml")) == scenario
    assert "[controller]" in scenario.to_toml() and "[controller]" not in Scenario().to_toml()
    assert Scenario.load(Scenario().save(tmp_path / "default.toml")) == Scenario()
    for text, message in (("[controller]\nlaw = 'nope'", "controller.law = 'nope': unknown control law"),
                          ("[controller]\ngain = 2", "controller.gain: unknown key; expected one of: law, options"),
                          ("[estimator]\nmethod = 'x_y_z:Class'", "estimator.method = 'x_y_z:Class': method")):
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises(InputError, match=message):
            Scenario.load(tmp_path / "bad.toml")


def test_campaign_rows_of_variants_keep_their_earlier_form():
    base = Scenario()
    paper = Task(task="s0-mv_paper", seed=0, estimator="mv_paper", point=()).scenario(base)
    assert (paper.estimator.method, paper.estimator.options) == ("mv", {"closed_loop_correction": False})
    walk = Task(task="s0-mv_rw", seed=0, estimator="mv_rw", point=()).scenario(base)
    assert (walk.estimator.method, walk.estimator.options) == ("mv_rw", {})


def test_fault_tables_random_walk_is_the_one_it_always_flew():
    scenario = Scenario().replace(flight={"plant": "linear", "duration_s": 1.0}, estimator={"method": "mv_rw"})
    truth = truth_for(scenario)
    q = np.abs(ParameterStructure.fc2(truth.theta).unknowns(truth.theta))      # what fault_report.py computed
    process_noise = loop_parts(scenario, truth=truth).identifier.config.process_noise
    np.testing.assert_array_equal(np.diag(process_noise), (0.01 * (q + 0.01)) ** 2)


@pytest.mark.parametrize("argv, amplitudes, scales", [
    ([], (1.0, 5.0, 15.0), (0.0, 0.5, 1.0, 1.5)),
    (["--amplitudes-deg", "1,5", "--excitation-scales", "0.5,1.5"], (1.0, 5.0), (0.5, 1.5)),
    (["--amplitudes-deg", "1", "5", "--excitation-scales", "0.5", "1.5"], (1.0, 5.0), (0.5, 1.5)),
    (["--excitation-scales"], (1.0, 5.0, 15.0), ()),
    (["--excitation-scales", "none"], (1.0, 5.0, 15.0), ()),
])
def test_validate_lists_are_comma_separated(argv, amplitudes, scales):
    args = build_parser().parse_args(["validate", *argv])
    assert validate_lists(args) == (amplitudes, scales)


def test_estimator_lists_are_comma_separated_or_repeated():
    parser = build_parser()
    for argv in (["--estimator", "mv,wls", "--estimator", "mv_paper"], ["--estimator", "mv", "--estimator",
                                                                      "wls, mv_paper"]):
        assert estimators(parser.parse_args(["compare", *argv])) == ["mv", "wls", "mv_paper"]


def test_docs_show_the_example_as_it_is():
    docs = (EXAMPLE.parents[1] / "docs" / "extending.md").read_text()
    for module in ("rls.py", "laws.py"):
        assert (EXAMPLE / "flightid_example" / module).read_text() in docs, module
    pyproject = (EXAMPLE / "pyproject.toml").read_text()
    declared = pyproject[pyproject.index("[project.entry-points"):pyproject.index("[tool.setuptools]")]
    assert declared.strip() in docs


def test_fault_settings_are_comma_separated_or_repeated():
    parser = build_parser()
    for argv in (["--fault", "outlier_rate=0.02,dropout_state=p"], ["--fault", "outlier_rate=0.02", "--fault",
                                                                     "dropout_state=p"]):
        faults = scenario_from_args(parser.parse_args(["fly", *argv])).faults
        assert (faults.outlier_rate, faults.dropout_state) == (0.02, "p")
