"""``flightid linearize`` / ``validate`` end to end, in-process."""

import csv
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
    assert main(["validate", "--out", str(tmp_path), "--amplitudes-deg", "1", "--duration", "5",
                 "--excitation-scales", "0.5", "1.5", "--flight-duration", "20"]) == 0
    out = capsys.readouterr().out
    assert "aileron" in out and "rudder" in out and "close" in out
    assert (tmp_path / "validation.png").stat().st_size > 10_000
    assert "farthest from trim" in out and "1.5/7.5" in out and "4.5/22.5" in out
    rows = list(csv.DictReader((tmp_path / "reachable_vs_trim.csv").open()))
    assert [float(r["scale"]) for r in rows] == [0.5, 1.5] and {r["end_reason"] for r in rows} == {"completed"}
    # a bigger manoeuvre: more sideslip, and a reachable model that is not the trim model's
    assert float(rows[1]["sideslip_rms_deg"]) > 2 * float(rows[0]["sideslip_rms_deg"])
    assert all(0 < float(r["difference_a11"]) < 1 and float(r["trim_a11"]) == pytest.approx(0.4373, abs=1e-4)
               for r in rows)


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
