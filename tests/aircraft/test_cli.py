"""``flightid linearize`` / ``validate`` end to end, in-process."""

import json

import pytest

from flightid.cli import main

pytestmark = pytest.mark.jsbsim


def test_linearize_prints_modes_and_writes_json(tmp_path, capsys):
    path = tmp_path / "fc2.json"
    assert main(["linearize", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    for text in ("roll subsidence", "spiral", "Dutch roll", "discrete A", "FC2"):
        assert text in out
    data = json.loads(path.read_text())
    assert data["condition"]["mach"] == 0.9 and data["states"] == ["p", "r", "beta", "phi"]


def test_validate_prints_table_and_writes_plot(tmp_path, capsys):
    assert main(["validate", "--out", str(tmp_path), "--amplitudes-deg", "1", "--duration", "5"]) == 0
    out = capsys.readouterr().out
    assert "aileron" in out and "rudder" in out and "close" in out
    assert (tmp_path / "validation.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "argv, message",
    [
        (["linearize", "--altitude-m", "25000"], "cannot trim"),
        (["linearize", "--altitude-m", "-100"], "altitude -100.0 m is not valid"),
        (["linearize", "--aircraft", "c172"], "unknown aircraft 'c172'"),
        (["linearize", "--dt", "0"], "dt"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
