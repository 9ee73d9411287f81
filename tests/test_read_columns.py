"""read_columns (reports/runfolder.py): a few numeric columns of a run's table without pandas, read and checked as
load_run reads and checks them; and the batch worker's on-target figure that uses it imports no pandas."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from run_fixture import FixtureSpec, build_run
from test_faults_tampered import edit_cell

from pgv.errors import InputError
from pgv.reports.runfolder import load_run, read_columns

SMALL = FixtureSpec(frames_per_segment=6, width=160, height=120, n_blobs=300)
COLUMNS = ("frame", "foa_id", "x_px", "y_px", "perceptibility_without", "is_vertex")


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_run(tmp_path_factory.mktemp("pristine") / "run", spec=SMALL)


def test_the_columns_are_load_runs(pristine):
    got = read_columns(pristine, "foas.csv", COLUMNS)
    foas = load_run(pristine, tables=("foas",)).foas
    assert len(foas) > 0
    for name in COLUMNS:
        want = foas[name].to_numpy()
        np.testing.assert_array_equal(got[name], want.astype(got[name].dtype))
    assert got["frame"].dtype == np.int64 and got["x_px"].dtype == np.float64
    assert np.isnan(got["perceptibility_without"]).any()  # empty cells (FOAs off the hull) as NaN


@pytest.mark.parametrize(("column", "value"), [("x_px", "1e308"), ("x_px", "abc"), ("foa_id", "1.5"),
                                               ("frame", ""), ("is_vertex", "2"), ("y_px", "inf")])
def test_a_tampered_cell_is_load_runs_sentence(pristine, tmp_path, column, value):
    run = tmp_path / "run"
    shutil.copytree(pristine, run)
    edit_cell("foas.csv", column, 2, value)(run)
    with pytest.raises(InputError) as expected:
        load_run(run, tables=("foas",))
    with pytest.raises(InputError) as got:
        read_columns(run, "foas.csv", COLUMNS)
    assert str(got.value) == str(expected.value)


def test_an_empty_or_ragged_table_is_unreadable(pristine, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(pristine, run)
    table = run / "segment_2" / "foas.csv"
    lines = table.read_bytes().decode("utf-8").split("\r\n")
    lines[1] += ",9"  # one cell more than the header on the first row
    table.write_text("\r\n".join(lines), encoding="utf-8", newline="")
    with pytest.raises(InputError, match=r"foas.csv: unreadable table \(row 1 has"):
        read_columns(run, "foas.csv", COLUMNS)
    table.write_text("", encoding="utf-8")
    with pytest.raises(InputError, match="unreadable table"):
        read_columns(run, "foas.csv", COLUMNS)
    with pytest.raises(InputError, match="unreadable table"):
        load_run(run, tables=("foas",))


def test_missing_tables_and_columns_and_unknown_names(pristine, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(pristine, run)
    (run / "segment_3" / "foas.csv").unlink()
    with pytest.raises(InputError, match="missing"):
        read_columns(run, "foas.csv", ("frame",))
    with pytest.raises(ValueError, match="no pgv table"):
        read_columns(pristine, "nothing.csv", ("frame",))
    with pytest.raises(ValueError, match="not numeric columns"):
        read_columns(pristine, "overall.csv", ("status",))


def test_the_on_target_figure_of_a_batch_worker_imports_no_pandas(tmp_path):
    # A synthetic dive with its truth file, analyzed; the figure a batch worker computes after it.
    root = Path(__file__).resolve().parents[1]
    video = tmp_path / "dive.mp4"
    pgv = [sys.executable, "-m", "pgv"]
    subprocess.run([*pgv, "simulate", "--out", str(video), "--seed", "4", "--duration", "2", "--size", "320x180",
                    "--quiet"], check=True, cwd=root)
    subprocess.run([*pgv, "analyze", str(video), "--out", str(tmp_path / "run"), "--quiet"], check=True, cwd=root)
    code = ("import sys; from pgv.batch.job import on_target_figures; "
            f"f = on_target_figures({str(video)!r}, {str(tmp_path / 'run')!r}); "
            "print(f['on_target_fraction'], 'pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    assert 0.0 <= float(out[0]) <= 1.0 and out[1] == "False"
