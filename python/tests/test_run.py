"""`sweep.run` writes the results folder `sweep run` writes and returns its metrics.csv as a
polars frame with the results contract's dtypes (docs/results.md)."""

import csv
import subprocess

import polars as pl
import pytest

import sweep

from conftest import ROOT

QUICK = ROOT / "grids" / "quick.toml"


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory, sweep_bin):
    """grids/quick.toml on the CPU backend, once through Python and once through the CLI."""
    tmp = tmp_path_factory.mktemp("quick")
    frame = sweep.run(QUICK, out=tmp / "py", backend="cpu")
    subprocess.run(
        [str(sweep_bin), "run", str(QUICK), "--out", str(tmp / "cli"), "--backend", "cpu", "--no-plots"],
        cwd=ROOT, check=True, capture_output=True,
    )
    return frame, tmp / "py", tmp / "cli"


def test_run_writes_the_folder_the_command_line_writes(quick_runs):
    _, py, cli = quick_runs
    for name in ["manifest.json", "metrics.csv", "summary.md"]:
        assert (py / name).is_file(), name
    assert not (py / "journal.jsonl").exists(), "a complete folder has no journal"
    assert (py / "metrics.csv").read_bytes() == (cli / "metrics.csv").read_bytes()


def test_the_frame_has_the_csv_columns_and_the_contract_dtypes(quick_runs):
    frame, py, _ = quick_runs
    with open(py / "metrics.csv", newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert frame.columns == header
    assert frame.height == len(rows) - 1 == 48
    metrics = header[header.index("status") + 1 :]
    # The 31 metrics, then a level per location (4) and default engine order (1, 2, 4, 6).
    assert len(metrics) == 31 + 4 * 4 and metrics[31] == "level_engine_o1_db"
    for c in metrics + ["window_lo_rpm", "window_hi_rpm", "operating.speed_rpm", "controller.slip_rpm"]:
        assert frame.schema[c] == pl.Float64, c
    assert frame.schema["window"] == pl.Int64
    assert frame.schema["id"] == pl.String and frame.schema["status"] == pl.String
    # A steady run has no window bounds: empty cells, Float64 nulls (not a string column).
    assert frame["window_lo_rpm"].null_count() == 48
    # Values as written: every cell of the file parses to the frame's value.
    for r, row in zip(frame.iter_rows(), rows[1:]):
        for v, cell in zip(r, row):
            assert v == (None if cell == "" else type(v)(cell) if not isinstance(v, str) else cell)


def test_a_grid_as_a_dict_runs_and_concatenates_with_the_file_run(quick_runs, tmp_path):
    frame, py, _ = quick_runs
    # quick.toml takes the default step (the automatic rule over its own instances); the dict grid
    # names the same step, read from the run's manifest, so that its instances are quick's.
    import json

    step = json.loads((py / "manifest.json").read_text())["step"]["dt_s"]
    grid = {
        "sweep": {"name": "dict", "scenario": "steady", "step": step},
        "base": {"operating.torque": 150},
        "axes": {"operating.speed_rpm": [1250], "controller.slip_rpm": [20, 40]},  # quick's axis order
    }
    small = sweep.run(grid, out=tmp_path / "dict", backend="cpu")
    assert small.height == 2 and small["status"].to_list() == ["completed"] * 2
    # Same parameters, same step: the same rows as the quick grid's.
    same = frame.filter((pl.col("operating.speed_rpm") == 1250) & pl.col("controller.slip_rpm").is_in([20, 40]))
    assert small.equals(same), "ids hash parameters, scenario and step: the same instances, the same rows"
    both = pl.concat([frame, small], how="vertical")
    assert both.height == 50 and both.schema == frame.schema


def test_a_bad_grid_raises_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match="operating.sped_rpm"):
        sweep.run({"sweep": {"name": "bad", "scenario": "steady"}, "axes": {"operating.sped_rpm": [1000]}}, out=tmp_path / "bad")
