"""The closed-loop study and the fault table give the same table in this process and on a real
Dask LocalCluster of two worker processes (test_campaign compares this process with a pool)."""

import json

import pytest
from test_campaign import rows_without_timing

from flightid.cli import main


def test_closed_loop_study_and_fault_table_on_dask_match_this_process(tmp_path):
    pytest.importorskip("dask.distributed")
    study = ["study", "--closed-loop", "--runs", "2", "--duration", "20", "--plants", "linear",
             "--excitations", "multisine", "--estimator", "mv,wls"]
    faults = ["faults", "--plant", "linear", "--duration", "6", "--estimator", "mv,wls"]
    for command, name in ((study, "study"), (faults, "faults")):
        assert main(command + ["--workers", "1", "--out", str(tmp_path / f"{name}-here")]) == 0
        assert main(command + ["--dask", "local", "--workers", "2", "--out", str(tmp_path / f"{name}-dask")]) == 0
    here, dask = (rows_without_timing(tmp_path / f"study-{where}" / "results.csv") for where in ("here", "dask"))
    assert len(here) == 4 and here == dask
    assert (tmp_path / "study-here" / "closed_loop.md").read_text() == \
        (tmp_path / "study-dask" / "closed_loop.md").read_text()
    here, dask = (json.loads((tmp_path / f"faults-{where}" / "faults.json").read_text()) for where in ("here", "dask"))
    assert len(here) == 2 * 7 and here == dask                      # in the table's order, whatever finished first
    assert (tmp_path / "faults-here" / "faults.md").read_text() == (tmp_path / "faults-dask" / "faults.md").read_text()


def test_dask_is_refused_by_the_open_loop_study(capsys):
    assert main(["study", "--dask", "local"]) == 2
    assert "--dask is an option of the closed-loop study" in capsys.readouterr().err


def test_a_malformed_scheduler_address_is_one_error_line(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    assert main(["faults", "--plant", "linear", "--duration", "4", "--estimator", "mv", "--dask", "nonsense",
                 "--out", str(tmp_path / "faults")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "--dask nonsense: no Dask scheduler answered" in error[0]
