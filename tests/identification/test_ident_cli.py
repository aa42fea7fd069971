"""``flightid identify`` on a CSV written to tmp_path."""

import json

import numpy as np
import pytest

from flightid.aircraft.condition import FC2
from flightid.aircraft.trim import TrimPoint
from flightid.aircraft.truth_model import TruthModel
from flightid.cli import main
from ident_model import SIGMA, T, noisy


def _write_csv(path, x, u):
    y = noisy(x, SIGMA, 1, seed=4)[0]
    u_full = np.vstack([u, u[-1:]])
    with open(path, "w") as f:
        f.write("time,p,r,beta,phi,aileron,rudder\n")
        for k in range(y.shape[0]):
            f.write(",".join(f"{v:.10g}" for v in [k * T, *y[k], *u_full[k]]) + "\n")


def test_identify_csv_prints_matrices_with_standard_errors(tmp_path, capsys, theta_true, flight):
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u)
    theta0 = tmp_path / "theta0.json"
    start = theta_true.copy()
    start[[0, 2]] *= 0.5
    theta0.write_text(json.dumps(start.tolist()))
    status = main(["identify", "--csv", str(path), "--theta0-json", str(theta0), "--estimator", "mv"])
    out = capsys.readouterr().out
    assert status == 0
    assert "method mv: 150 updates, 0 skipped" in out
    assert out.count("+-") == 12 and out.count("(known)") == 12
    assert "A:" in out and "B:" in out and "beta" in out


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


def test_missing_column_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,aileron,rudder\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 1: missing column(s) ['phi']" in err


def test_non_numeric_cell_names_line_and_column(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,phi,aileron,rudder\n0,0,0,0,0,0,0\n0.2,0,0,abc,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 3, column 'beta': 'abc' is not a number" in err
