"""``flightid identify`` on a CSV written to tmp_path."""

import json

import numpy as np
import pytest

from flightid import cli

from conftest import SIGMA, T, noisy


@pytest.fixture
def main(monkeypatch):
    # Only this subcommand: other subcommands live on other branches.
    monkeypatch.setattr(cli, "COMMAND_MODULES", ["flightid.testbed.commands.identify"])
    return cli.main


def _write_csv(path, x, u):
    y = noisy(x, SIGMA, 1, seed=4)[0]
    u_full = np.vstack([u, u[-1:]])
    with open(path, "w") as f:
        f.write("time,p,r,beta,phi,aileron,rudder\n")
        for k in range(y.shape[0]):
            f.write(",".join(f"{v:.10g}" for v in [k * T, *y[k], *u_full[k]]) + "\n")


def test_identify_csv_prints_matrices_with_standard_errors(main, tmp_path, capsys, theta_true, flight):
    x, u = flight
    path = tmp_path / "flight.csv"
    _write_csv(path, x, u)
    theta0 = tmp_path / "theta0.json"
    start = theta_true.copy()
    start[[0, 2]] *= 0.5
    theta0.write_text(json.dumps(start.tolist()))
    status = main(["identify", "--csv", str(path), "--theta0-json", str(theta0), "--method", "mv"])
    out = capsys.readouterr().out
    assert status == 0
    assert "method mv: 150 updates, 0 skipped" in out
    assert out.count("+-") == 12 and out.count("(known)") == 12
    assert "A:" in out and "B:" in out and "beta" in out


def test_missing_column_is_one_line_error(main, tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,aileron,rudder\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 1: missing column(s) ['phi']" in err


def test_non_numeric_cell_names_line_and_column(main, tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("time,p,r,beta,phi,aileron,rudder\n0,0,0,0,0,0,0\n0.2,0,0,abc,0,0,0\n")
    assert main(["identify", "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}, line 3, column 'beta': 'abc' is not a number" in err
