"""``flightid campaign``: tasks, the appended results table, resume, and the Dask backend."""

import csv

import numpy as np
import pytest

from flightid.cli import main
from flightid.errors import InputError
from flightid.evidence.campaign import (
    CHUNK_ROWS,
    ResultsTable,
    campaign_tasks,
    parse_grid,
    run_campaign,
    summarize,
    summary_column,
)
from flightid.testbed.scenario import Scenario

BASE = Scenario().replace(flight={"plant": "linear", "duration_s": 6.0})


def rows_without_timing(path):
    with open(path, newline="") as handle:
        rows = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(handle)]
    return sorted(rows, key=lambda r: r["task"])


def test_grid_and_tasks():
    grid = parse_grid("noise_scale=0.5,1 mach=0.9")
    assert grid == {"noise_scale": [0.5, 1.0], "mach": [0.9]}
    tasks = campaign_tasks(runs=3, grid=grid, estimators=["mv", "wls"])
    assert len(tasks) == 2 * 1 * 2 * 3 and len({t.task for t in tasks}) == len(tasks)
    scenario = tasks[0].scenario(BASE)
    assert scenario.noise.scale == 0.5 and scenario.flight.mach == 0.9 and scenario.flight.seed == 0
    with pytest.raises(InputError, match="unknown key 'wind'"):
        parse_grid("wind=1,2")
    with pytest.raises(InputError, match="expected noise_scale=number"):
        parse_grid("noise_scale=a")


def test_interrupted_campaign_resumes_with_only_the_missing_tasks(tmp_path):
    tasks = campaign_tasks(runs=3, grid={"noise_scale": [1.0]}, estimators=["mv", "wls"])
    # A first campaign that finished only part of its tasks (as after an interruption).
    run_campaign(BASE, tasks[:2], out=tmp_path, workers=1)
    with pytest.raises(InputError, match="--resume"):
        run_campaign(BASE, tasks, out=tmp_path, workers=1)
    table = run_campaign(BASE, tasks, out=tmp_path, workers=2, resume=True)
    assert sorted(r["task"] for r in table.rows) == sorted(t.task for t in tasks)
    assert len(ResultsTable(tmp_path / "results.csv").rows) == len(tasks)  # no task twice
    text, records = summarize(table.columns_with(summary_column), grid_keys=["noise_scale"])
    assert [r["runs"] for r in records] == [3, 3] and "tracking ratio" in text
    sensitive = table.rows[0]["sensitive_parameters"].split()     # the case's, named by every run's row
    assert sensitive and all(r["sensitive_parameters"] == sensitive for r in records)
    header, _, first = [line.split(" | ") for line in text.splitlines() if line.startswith("|")][:3]
    assert first[header.index("sensitive")] == str(len(sensitive))


def test_a_folder_begun_by_an_earlier_version_resumes_with_its_own_columns(tmp_path):
    tasks = campaign_tasks(runs=2, grid={}, estimators=["mv"])
    run_campaign(BASE, tasks[:1], out=tmp_path, workers=1)
    path = tmp_path / "results.csv"
    with open(path, newline="") as handle:                 # as written before a figure was added
        old = [{k: v for k, v in row.items() if k != "rudder_own_share"} for row in csv.DictReader(handle)]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(old[0]))
        writer.writeheader()
        writer.writerows(old)
    run_campaign(BASE, tasks, out=tmp_path, workers=1, resume=True)
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 and "rudder_own_share" not in rows[1] and rows[1]["completed"] == "1"


def test_process_pool_and_serial_give_the_same_table(tmp_path):
    tasks = campaign_tasks(runs=2, grid={}, estimators=["mv"])
    run_campaign(BASE, tasks, out=tmp_path / "serial", workers=1)
    run_campaign(BASE, tasks, out=tmp_path / "pool", workers=2)
    serial, pool = (rows_without_timing(tmp_path / name / "results.csv") for name in ("serial", "pool"))
    assert serial == pool


def test_campaign_command_on_dask_local_matches_the_process_pool(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    common = ["campaign", "--runs", "2", "--duration", "5", "--estimator", "mv,wls", "--grid", "noise_scale=1,2"]
    assert main(common + ["--out", str(tmp_path / "pool")]) == 0
    assert main(common + ["--dask", "local", "--out", str(tmp_path / "dask")]) == 0
    pool, dask = (rows_without_timing(tmp_path / name / "results.csv") for name in ("pool", "dask"))
    assert pool == dask
    summary = (tmp_path / "dask" / "summary.md").read_text()
    assert "| 2 | mv |" in summary
    assert (tmp_path / "dask" / "campaign.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, message", [
    (["campaign", "--runs", "0"], "--runs 0"),
    (["campaign", "--estimator", "mv,nope"], "--estimator: unknown nope"),
    (["campaign", "--grid", "gust=1"], "unknown key 'gust'"),
])
def test_campaign_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_the_table_reads_back_only_the_columns_asked_for(tmp_path):
    table = ResultsTable(tmp_path / "results.csv")
    for task, figure in (("a", 1.5), ("b", None)):
        table.append({"task": task, "tracking_ratio": figure, "other": "x"})
    assert table.finished == 2 and table.done == {"a", "b"}
    assert table.rows_with(lambda column: column != "other") == [{"task": "a", "tracking_ratio": "1.5"},
                                                                 {"task": "b", "tracking_ratio": ""}]
    table.close()
    again = ResultsTable(tmp_path / "results.csv")
    assert again.done == {"a", "b"} and again.rows == [{"task": "a", "tracking_ratio": "1.5", "other": "x"},
                                                       {"task": "b", "tracking_ratio": "", "other": "x"}]


def test_the_summary_columns_are_read_as_arrays_across_chunks(tmp_path):
    table = ResultsTable(tmp_path / "results.csv")
    runs = 2 * CHUNK_ROWS + 7
    for k in range(runs):                       # (the estimator a text column, an empty figure as NaN)
        table.append({"task": f"t{k}", "estimator": "mv" if k % 2 else "wls", "tracking_ratio": "" if k == 5 else k,
                      "unread": "x"})
    table.close()
    columns = table.columns_with(lambda column: column in ("estimator", "tracking_ratio"))
    assert set(columns) == {"estimator", "tracking_ratio"} and len(columns["estimator"]) == runs
    assert list(columns["estimator"][:2]) == ["wls", "mv"] and columns["tracking_ratio"].dtype == float
    assert np.isnan(columns["tracking_ratio"][5]) and columns["tracking_ratio"][-1] == runs - 1
