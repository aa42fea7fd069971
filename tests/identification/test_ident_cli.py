"""``flightid identify`` on a CSV that is not a run's history.csv, written to tmp_path (run folders:
test_ident_run_folder.py)."""

import json
import re

import numpy as np
import pytest

from flightid.aircraft.condition import FC2
from flightid.aircraft.trim import TrimPoint
from flightid.aircraft.truth_model import TruthModel, build_truth_model
from flightid.cli import main
from flightid.commands import identify as identify_command
from ident_model import SIGMA, T, noisy


@pytest.fixture(autouse=True)
def no_figure(monkeypatch):
    """estimates.png takes a second to draw (it is drawn in test_ident_run_folder.py)."""
    monkeypatch.setattr(identify_command, "plot_estimates", lambda result, *, path, bound: path.touch())


def _write_csv(path, x, u, *, scale=1.0, header="time,p,r,beta,phi,aileron,rudder", times=None):
    """Row k: t(k), y(k), u(k) (the last row repeats the last input), the values times ``scale``."""
    y = noisy(x, SIGMA, 1, seed=4)[0]
    u_full = np.vstack([u, u[-1:]])
    times = T * np.arange(y.shape[0]) if times is None else times
    with open(path, "w") as f:
        f.write(header + "\n")
        for k in range(y.shape[0]):
            f.write(",".join(f"{v:.10g}" for v in [times[k], *(scale * y[k]), *(scale * u_full[k])]) + "\n")


def _start(tmp_path, theta_true):
    path = tmp_path / "theta0.json"
    start = theta_true.copy()
    start[[0, 2]] *= 0.5
    path.write_text(json.dumps(start.tolist()))
    return path


def test_identify_csv_prints_matrices_with_standard_errors(tmp_path, capsys, theta_true, flight):
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u)
    status = main(["identify", "--csv", str(path), "--theta0-json", str(_start(tmp_path, theta_true)),
                   "--estimator", "mv"])
    out = capsys.readouterr().out
    assert status == 0
    assert "method mv: 150 updates, 0 skipped" in out
    assert out.count("+-") == 12 and out.count("(known)") == 12
    assert "A:" in out and "B:" in out and "beta" in out
    assert f"known rows (r, phi) from --theta0-json {tmp_path / 'theta0.json'}" in out


def identified_a11(out: str) -> float:
    row = next(line for line in out.splitlines() if line.strip().startswith("p ") and "+-" in line)
    return float(row.split()[1])


def test_noise_is_given_in_degrees_and_a_truth_model_starts_it(tmp_path, capsys, theta_true, flight):
    # The noise of the CSV is SIGMA = 2, 1, 0.5, 1 deg (/s); said in degrees it identifies a11 well
    # (given in radians as numbers of degrees it did not: a11 = 10.85 against 0.44).
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u)
    start = theta_true.copy()
    start[[0, 2]] *= 0.5
    model = TruthModel(A=start[:, :4], B=start[:, 4:], A_continuous=np.zeros((4, 4)), B_continuous=np.zeros((4, 2)),
                       dt=T, condition=FC2, trim=TrimPoint(*[0.0] * 11), input_limits_rad=(0.375, 0.524))
    model.save(tmp_path / "truth.json")
    assert main(["identify", "--csv", str(path), "--theta0-json", str(tmp_path / "truth.json"),
                 "--noise-std-deg", "2,1,0.5,1"]) == 0
    assert identified_a11(capsys.readouterr().out) == pytest.approx(theta_true[0, 0], rel=0.1)


def test_a_truth_model_at_another_sample_time_is_refused(tmp_path, capsys, flight):
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u, times=0.1 * np.arange(x.shape[0]))
    build_truth_model().save(tmp_path / "truth.json")           # T = 0.2 s; the CSV samples every 0.1 s
    assert main(["identify", "--csv", str(path), "--theta0-json", str(tmp_path / "truth.json")]) == 2
    assert "its model is discretised at T = 0.2 s; the data sample every 0.1 s" in capsys.readouterr().err


def test_missing_column_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,aileron,rudder\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 1: missing column(s) ['phi'] for the states (measured_NAME or NAME)" in err


def test_non_numeric_cell_names_line_and_column(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,phi,aileron,rudder\n0,0,0,0,0,0,0\n0.2,0,0,abc,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 3, column 'beta': 'abc' is not a number" in err


def test_known_rows_default_to_the_named_truth_model(tmp_path, capsys, flight):
    # Without --theta0-json the known rows were zeros, printed as known.
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u)
    assert main(["identify", "--csv", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert ("known rows (r, phi) from the truth model of the default flight condition (FC2 (Mach 0.9, 3000 m), "
            "f16 bare, T = 0.2 s)") in out
    theta = np.array(json.loads((tmp_path / "out" / "estimates.json").read_text())["theta"])
    truth = build_truth_model()
    np.testing.assert_array_equal(theta[[1, 3]], truth.theta[[1, 3]])


def test_a_csv_in_degrees_is_refused_unless_it_says_so(tmp_path, capsys, theta_true, flight):
    x, u = flight
    radians, degrees = tmp_path / "rad.csv", tmp_path / "deg.csv"
    _write_csv(radians, x, u)
    _write_csv(degrees, x, u, scale=180 / np.pi)
    start = str(_start(tmp_path, theta_true))
    assert main(["identify", "--csv", str(degrees), "--theta0-json", start]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert re.search(r"line \d+, column '(p|r|beta|phi|aileron|rudder)': .* is implausible in rad(/s)? \(above "
                     r"(10|3\.2)\); if the file is in degrees give --units deg", err), err
    for path, units in ((radians, "rad"), (degrees, "deg")):
        assert main(["identify", "--csv", str(path), "--theta0-json", start, "--units", units,
                     "--out", str(tmp_path / units)]) == 0
    capsys.readouterr()
    rad, deg = (json.loads((tmp_path / units / "estimates.json").read_text()) for units in ("rad", "deg"))
    assert deg["units"] == "deg" and rad["units"] == "rad"
    np.testing.assert_allclose(deg["values"], rad["values"], rtol=1e-6)


def test_an_all_nan_file_or_too_few_pairs_is_exit_status_2(tmp_path, capsys, flight):
    nan = tmp_path / "nan.csv"
    nan.write_text("time,p,r,beta,phi,aileron,rudder\n" + "".join(f"{0.2 * k:g}" + ",nan" * 6 + "\n"
                                                                  for k in range(151)))
    assert main(["identify", "--csv", str(nan)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "0 usable pair(s) of 75 scheduled (75 with a missing value, 0 across gaps, 0 refused); expected at " \
           "least 12, the number of unknowns" in err
    x, u = flight
    short = tmp_path / "short.csv"
    _write_csv(short, x[:12], u[:11])                  # 11 pairs, every pair (ell = 1 for WLS): 11 < 12
    assert main(["identify", "--csv", str(short), "--estimator", "wls"]) == 2
    assert "11 usable pair(s) of 11 scheduled" in capsys.readouterr().err


def test_repeated_decreasing_and_irregular_times_are_errors(tmp_path, capsys, flight):
    x, u = flight
    times = T * np.arange(x.shape[0])
    cases = {"repeated": (np.where(np.arange(times.size) == 9, times[8], times),
                          "line 10 and line 11: the same time 1.6; expected strictly increasing times"),
             "decreasing": (np.where(np.arange(times.size) == 9, times[8] - 0.1, times),
                            "line 11: time 1.5 is before line 10's 1.6; expected increasing times"),
             "irregular": (np.where(np.arange(times.size) >= 20, times + 0.05, times),
                           "line 22 (4.05), line 23 (4.25), line 24 (4.45), line 25 (4.65), line 26 (4.85) and 276 "
                           "more: not on the sample grid 0 + k T, T = 0.2; expected regular sampling")}
    for name, (shifted, message) in cases.items():
        path = tmp_path / f"{name}.csv"
        _write_csv(path, x, u, times=shifted)
        assert main(["identify", "--csv", str(path)]) == 2, name
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{path}, {message}" in err, err


def test_the_sample_time_is_inferred_from_the_time_column(tmp_path, capsys, theta_true, flight):
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u, times=100.0 + T * np.arange(x.shape[0]))
    assert main(["identify", "--csv", str(path), "--theta0-json", str(_start(tmp_path, theta_true))]) == 0
    assert "T = 0.2 s" in capsys.readouterr().out


def test_help_reads_cleanly(capsys):
    with pytest.raises(SystemExit):
        main(["identify", "--help"])
    text = capsys.readouterr().out
    assert "history.csv" in text and "--units" in text and "--out" in text
    assert "``" not in text and not re.search(r":(func|mod|data|class|attr|meth):", text), text
