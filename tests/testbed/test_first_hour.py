"""What a new user meets in the first hour: nothing silently wrong, one spelling, clear errors."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightid.cli import build_parser, main
from flightid.evidence.campaign import IDENTITY_COLUMNS
from flightid.testbed.scenario import Scenario

SRC = Path(__file__).resolve().parents[2] / "src"


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def one_line_error(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


# --------------------------------------------------------------------- campaigns know their scenario
def test_resume_into_another_scenario_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "--plant", "linear", "--runs", "2", "--duration", "4", "--estimator", "mv",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    before = {path.name: path.read_bytes() for path in out.iterdir()}
    assert main(["campaign", "--plant", "jsbsim", "--runs", "3", "--duration", "4", "--estimator", "mv",
                 "--resume", "--out", str(out)]) == 2
    one_line_error(capsys, "flight.plant = 'linear' -> 'jsbsim'")
    assert main(["campaign", "--plant", "linear", "--runs", "3", "--duration", "4", "--estimator", "mv",
                 "--noise-scale", "3", "--resume", "--out", str(out)]) == 2
    one_line_error(capsys, "noise.scale = 1.0 -> 3.0")
    assert {path.name: path.read_bytes() for path in out.iterdir()} == before
    # The same scenario resumes, and every row says what it ran.
    assert main(["campaign", "--plant", "linear", "--runs", "3", "--duration", "4", "--estimator", "mv",
                 "--resume", "--out", str(out)]) == 0
    rows = read_rows(out / "results.csv")
    assert sorted(int(r["seed"]) for r in rows) == [0, 1, 2]
    for row in rows:
        assert set(IDENTITY_COLUMNS) <= set(row)
        assert row["plant"] == "linear" and float(row["noise_scale"]) == 1.0 and row["excitation"] == "multisine"
    assert len({r["fingerprint"] for r in rows}) == 3           # each seed's scenario is its own


def test_the_config_file_gives_what_no_flag_overrides(tmp_path, capsys):
    config = Scenario().replace(flight={"plant": "linear", "duration_s": 3.0}, noise={"scale": 2.0}).save(
        tmp_path / "config.toml")
    assert main(["campaign", "--config", str(config), "--runs", "1", "--estimator", "mv",
                 "--out", str(tmp_path / "c")]) == 0
    row = read_rows(tmp_path / "c" / "results.csv")[0]
    assert row["plant"] == "linear" and float(row["noise_scale"]) == 2.0
    # A flag wins over the file.
    assert main(["fly", "--config", str(config), "--noise-scale", "0.5", "--out", str(tmp_path / "f")]) == 0
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["plant"] == "linear" and summary["noise_std_deg"][0] == pytest.approx(1.0)


@pytest.mark.parametrize("command", ["fly", "compare", "campaign", "faults"])
def test_every_flying_command_has_the_same_default_plant_and_says_it(command, capsys):
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default jsbsim)" in text
    for option in ("--mach", "--altitude-m", "--estimator", "--excitation", "--out"):
        assert option in text


# --------------------------------------------------------------------- no tracebacks
def test_an_out_that_is_a_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "taken"
    path.write_text("x")
    assert main(["fly", "--plant", "linear", "--duration", "1", "--out", str(path)]) == 2
    one_line_error(capsys, "is a file")


def test_a_duration_too_long_for_memory_is_one_line(tmp_path, capsys):
    assert main(["fly", "--plant", "linear", "--duration", "1e9", "--out", str(tmp_path / "f")]) == 2
    one_line_error(capsys, "GiB of history")


def test_a_misspelled_option_shows_the_subcommand_usage(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["fly", "--durration", "5"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: flightid fly" in err and "--durration" in err


# --------------------------------------------------------------------- defaults that work together
def test_fly_and_compare_take_the_flight_condition(tmp_path, capsys):
    assert main(["fly", "--plant", "linear", "--mach", "0.8", "--altitude-m", "2000", "--duration", "2",
                 "--out", str(tmp_path / "f")]) == 0
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["condition"]["mach"] == 0.8 and summary["condition"]["altitude_m"] == 2000.0
    assert main(["compare", "--plant", "linear", "--mach", "0.8", "--altitude-m", "2000", "--duration", "2",
                 "--estimator", "mv", "--estimator", "wls", "--out", str(tmp_path / "c")]) == 0
    runs = json.loads((tmp_path / "c" / "summary.json").read_text())["runs"]
    assert set(runs) == {"mv", "wls"} and runs["wls"]["condition"]["mach"] == 0.8


def test_study_takes_a_short_duration_without_horizons(tmp_path, capsys):
    assert main(["study", "--runs", "2", "--duration", "10", "--noise-scales", "1", "--estimator", "mv",
                 "--workers", "1", "--out", str(tmp_path / "s")]) == 0
    assert "at 10 s" in (tmp_path / "s" / "study.md").read_text()


@pytest.mark.jsbsim
def test_validate_writes_a_new_timestamped_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "--amplitudes-deg", "1", "--duration", "2", "--excitation-scales"]) == 0
    folders = list((tmp_path / "runs").glob("validate-*"))
    assert len(folders) == 1 and (folders[0] / "validation.png").exists()


def test_the_parser_imports_no_heavy_library():
    # `flightid --help` and argument errors answer without numba, SciPy, JSBSim's models, matplotlib
    # or python-control (together seconds of imports).
    code = ("import sys; from flightid.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'control', 'pymavlink') if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(SRC), "PATH": ""})
    assert run.returncode == 0 and run.stdout.strip() == "[]", run.stdout + run.stderr


# --------------------------------------------------------------------- documented outputs
def test_every_history_column_is_documented(tmp_path, capsys):
    assert main(["fly", "--plant", "linear", "--duration", "2", "--out", str(tmp_path / "f")]) == 0
    with open(tmp_path / "f" / "history.csv") as handle:
        columns = next(csv.reader(handle))
    documentation = (SRC.parent / "docs" / "run_folder.md").read_text()
    missing = [c for c in columns if f"`{c}`" not in documentation]
    assert not missing, missing


def test_fly_draws_the_surfaces_with_units(tmp_path, capsys):
    assert main(["fly", "--plant", "linear", "--duration", "4", "--out", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "surfaces.png").stat().st_size > 10_000
    assert "surfaces.png" in capsys.readouterr().out


def test_a_run_that_ends_before_its_first_pair_still_reports(tmp_path):
    # (a Ctrl-C in the first 0.4 s ended `flightid fly` with KeyError: 'reachable', exit 1)
    done = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "flightid.cli", "fly", "--plant",
                           "linear", "--duration", "0.2", "--estimator", "mv", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "nothing to score yet" in done.stdout and "ended before 15 s" in done.stdout
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["completed"] is True


def test_robust_limits_keep_a_large_transient_from_flattening_the_rest():
    from flightid.evidence.plots import robust_limits

    t = np.linspace(0, 60, 301)
    calm = [1.0 + 0.01 * np.sin(t), 1.0 + 0.02 * np.cos(t)]
    wild = np.where(t < 5, -350.0, 1.0)                      # IV's transient in the default compare
    low, high = robust_limits([*calm, wild], keep=[1.0, 1.5])
    assert -1.0 < low < 1.0 and 1.5 < high < 3.0


def test_bench_says_what_it_is_doing(capsys):
    pytest.importorskip("filterpy")
    assert main(["bench", "--quick"]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("flightid bench:") == 6
    assert "x filterpy" in captured.out and "x JSBSim" in captured.out and "x per-run" in captured.out
    # the default scenario's identifier and MV, flown in the same run
    for method in {Scenario().estimator.method, "mv"}:
        assert f"closed loop: JSBSim + hold + {method.upper()} +" in captured.out
    # where a sample's time goes, on both plants: every stage, the shares adding up to the sample
    for plant in ("jsbsim", "linear"):
        table = captured.out.split(f"the default scenario on the {plant} plant")[1].split("\n\n")[0]
        rows = [line for line in table.splitlines()[2:] if line.strip()]
        assert [row.split("  ")[1].strip() for row in rows][:2] == ["plant step", "measurement and sensor faults"]
        shares = [float(row.rsplit(None, 1)[1].rstrip("%")) for row in rows[:-1]]
        assert all(share >= 0 for share in shares) and abs(sum(shares) - 100) <= len(shares)
    # the batched linear loop beside the per-run one, and where a batched run-sample's time goes
    assert all(what in captured.out for what in ("loop, per run", "loop, batched", "campaign task, batched"))
    table = captured.out.split("Where a batched linear run-sample's time goes")[1]
    rows = [line for line in table.splitlines()[2:] if line.strip()]
    assert rows[0].split("  ")[1].strip().startswith("state filter") and rows[-1].strip().startswith("one run-sample")
    shares = [float(row.rsplit(None, 1)[1].rstrip("%")) for row in rows[:-1]]
    assert all(share >= 0 for share in shares) and abs(sum(shares) - 100) <= len(shares)


def test_out_never_overwrites_a_folder_that_holds_anything(tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    assert main(["fly", "--plant", "linear", "--duration", "1", "--out", str(tmp_path / "taken")]) == 2
    assert "holds files already" in capsys.readouterr().err
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine" and len(list((tmp_path / "taken").iterdir())) == 1
    (tmp_path / "empty").mkdir()
    assert main(["fly", "--plant", "linear", "--duration", "1", "--out", str(tmp_path / "empty")]) == 0


def test_default_run_folders_do_not_collide(tmp_path, monkeypatch):
    import flightid.commands.options as options

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(options.time, "strftime", lambda _: "20261218-120000")     # the same second twice
    for _ in range(2):
        assert main(["fly", "--plant", "linear", "--duration", "1"]) == 0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["fly-20261218-120000", "fly-20261218-120000-2"]


def test_the_first_run_says_it_is_compiling(tmp_path, monkeypatch, capsys):
    import flightid.cli as cli

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "cache").mkdir()
    assert not cli.kernels_cached()
    # (the kernels this process compiled stay compiled: the run itself is quick, the message is what counts)
    assert main(["fly", "--plant", "linear", "--duration", "1", "--out", str(tmp_path / "f")]) == 0
    assert "compiling its numerical kernels on first use" in capsys.readouterr().err
    (tmp_path / "cache" / "flightid" / "compiled.affine-1.py311.nbi").parent.mkdir(parents=True)
    (tmp_path / "cache" / "flightid" / "compiled.affine-1.py311.nbi").write_bytes(b"")
    assert cli.kernels_cached()
    assert main(["fly", "--plant", "linear", "--duration", "1", "--out", str(tmp_path / "g")]) == 0
    assert "compiling" not in capsys.readouterr().err


def test_a_diverged_run_is_flagged_in_the_comparison():
    from flightid.evidence.compare import run_verdict

    # (IV in the default compare ended 1123 % off and was reported "completed yes")
    diverged = {"completed": True, "identification": {"worst_sensitive_relative_error_vs_reachable": [0.4, 11.23]}}
    assert run_verdict(diverged) == "yes, **diverged** (worst 1123 %)"
    assert run_verdict({**diverged, "identification": {"worst_sensitive_relative_error_vs_reachable": [0.04]}}) == "yes"
    assert run_verdict({"completed": False, "end_reason": "left the envelope"}) == "no: left the envelope"
