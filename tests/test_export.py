"""``pgv export``: VIAME CSV (checked against its definition and read back as DIVE imports it), MOTChallenge (read by
py-motmetrics), Parquet (read by pandas); the command's outputs, errors and JSON."""

import csv
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from run_fixture import FixtureSpec, build_run
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.perceptibility.params import AnalysisParams
from pgv.reports.export import MOT_SIDECAR, export_run
from pgv.reports.runfolder import load_run
from pgv.reports.tables import FOAS, OVERALL, REMOVED
from pgv.run import analyze_video

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "reef_approach.mp4"
runner = CliRunner()


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """The sample dive's first 60 frames (three segments of 20), removing with the paper's every-frame policy so that
    removed vertices are exported too (the default policy removes only what is about to leave: few in 60 frames)."""
    run = tmp_path_factory.mktemp("sample") / "reef_approach"
    analyze_video(SAMPLE, run, AnalysisParams.from_options(end=60, policy="every"))
    return run


@pytest.fixture(scope="module")
def fixture_run(tmp_path_factory):
    return build_run(tmp_path_factory.mktemp("fixture") / "run", spec=FixtureSpec(frames_per_segment=8))


def all_foas(run_dir):
    run = load_run(run_dir)
    return pd.concat([s.foas.assign(segment=k) for k, s in run.segments.items()], ignore_index=True), run


# ----------------------------------------------------------------------------------------------- VIAME CSV

_NUMBER = r"-?[0-9]+(?:\.[0-9]+)?(?:e[+-]?[0-9]+)?"
_TIME = re.compile(r"^[0-9]{2}:[0-5][0-9]:[0-5][0-9]\.[0-9]{6}$")
_KP = re.compile(rf"^\(kp\) (\S+) ({_NUMBER}) ({_NUMBER})$")
_ATR = re.compile(r"^\(atr\) (\S+) (\S+)$")


def validate_viame(path, width, height):
    """Check a VIAME CSV against the format's definition; return its detection rows as lists of fields.

    VIAME manual, "Detection File Formats": comment lines start with '#'; a detection row is 1 track id, 2 video or
    image identifier, 3 unique frame identifier, 4-7 the box TL_x, TL_y, BR_x, BR_y, 8 detection confidence, 9 target
    length (0 or -1 if invalid), then species/confidence pairs, then optional (kp) NAME X Y keypoints and (atr) NAME
    VALUE attributes (DIVE also takes (trk-atr) and (poly), which pgv does not write).
    """
    text = Path(path).read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0].startswith("# 1: Detection or Track-id") and lines[1].startswith("# metadata")
    assert re.search(r"fps: [0-9.]+", lines[1])
    rows = [r for r in csv.reader(lines) if r and not r[0].startswith("#")]
    seen = set()
    for row in rows:
        assert len(row) >= 11, row
        track, stamp, frame = int(row[0]), row[1], int(row[2])
        assert track >= 0 and frame >= 0 and _TIME.match(stamp), row
        x0, y0, x1, y1 = map(float, row[3:7])
        assert 0 <= x0 <= x1 <= width - 1 and 0 <= y0 <= y1 <= height - 1, row
        assert 0.0 <= float(row[7]) <= 1.0, row
        assert float(row[8]) == -1 or float(row[8]) >= 0, row
        i = 9
        while i < len(row) and not row[i].startswith("("):  # species, confidence pairs
            assert row[i] and 0.0 <= float(row[i + 1]) <= 1.0, row
            i += 2
        assert i > 9, "at least one species/confidence pair"
        for field in row[i:]:
            kp, atr = _KP.match(field), _ATR.match(field)
            assert kp or atr, field
            if kp:
                assert x0 <= float(kp[2]) <= x1 and y0 <= float(kp[3]) <= y1, row  # the point inside its box
        assert (track, frame) not in seen, "one detection per track and frame"
        seen.add((track, frame))
    return rows


def dive_import(rows):
    """Tracks as DIVE's VIAME CSV import builds them (its serializer's rules): id -> begin, end, features."""

    def deduce(value):
        if value in ("true", "false"):
            return value == "true"
        try:
            return float(value)
        except ValueError:
            return value

    tracks = {}
    for row in rows:
        track = tracks.setdefault(int(row[0]), {"begin": int(row[2]), "end": int(row[2]), "features": []})
        pairs = [(row[i], float(row[i + 1])) for i in range(9, len(row), 2)
                 if i + 1 < len(row) and row[i] and row[i + 1] and not row[i].startswith("(")]
        feature = {"frame": int(row[2]), "bounds": [round(float(x)) for x in row[3:7]], "attributes": {},
                   "confidencePairs": pairs}
        for field in row[9 + 2 * len(pairs):]:
            if m := re.match(r"^\(kp\) head (-?[0-9]+\.*-?[0-9]*) (-?[0-9]+\.*-?[0-9]*)", field):
                feature["head"] = (float(m[1]), float(m[2]))
            if m := re.match(r"^\(atr\) (.*?)\s(.+)", field):
                feature["attributes"][m[1]] = deduce(m[2])
        track["begin"] = min(track["begin"], feature["frame"])
        track["end"] = max(track["end"], feature["frame"])
        track["features"].append(feature)
    return tracks


def test_viame_csv_follows_the_definition_and_reads_back_as_the_foa_tracks(sample_run):
    path = export_run(sample_run, "viame")[0]
    assert path == sample_run / "tracks.viame.csv"
    foas, run = all_foas(sample_run)
    rows = validate_viame(path, *run.image_size)
    assert len(rows) == len(foas)
    tracks = dive_import(rows)
    assert sorted(tracks) == sorted(foas["foa_id"].unique())
    for foa_id, group in foas.groupby("foa_id"):
        track = tracks[int(foa_id)]
        assert (track["begin"], track["end"]) == (group["frame"].min(), group["frame"].max())
        by_frame = {f["frame"]: f for f in track["features"]}
        for r in group.itertuples():
            feature = by_frame[r.frame]
            assert feature["head"] == pytest.approx((r.x_px, r.y_px), abs=1e-3)
            assert feature["attributes"]["removed"] is bool(r.removed)
            assert feature["attributes"]["is_vertex"] is bool(r.is_vertex)
            assert feature["attributes"]["saliency"] == pytest.approx(r.saliency, abs=1e-6)
            assert feature["attributes"]["perceptibility"] == pytest.approx(r.perceptibility, rel=1e-8)
            assert feature["confidencePairs"] == [("foa", pytest.approx(r.saliency, abs=1e-6))]
    assert any(f["attributes"]["removed"] for t in tracks.values() for f in t["features"])  # removed rows flagged


def test_viame_boxes_are_the_superpixel_step_or_the_given_size(fixture_run, tmp_path):
    run = load_run(fixture_run)
    rows = validate_viame(export_run(fixture_run, "viame", tmp_path / "fixed.csv", box_px=10)[0], *run.image_size)
    sides = np.array([[float(r[5]) - float(r[3]), float(r[6]) - float(r[4])] for r in rows])
    inside = (sides > 9.999).all(axis=1)  # boxes not clipped by the image border are 10 px
    assert inside.mean() > 0.8 and np.allclose(sides[inside], 10.0)
    rows = validate_viame(export_run(fixture_run, "viame", tmp_path / "auto.csv")[0], *run.image_size)
    first = rows[0]
    overall = run.segments[1].overall.set_index("frame").loc[int(first[2])]
    step = np.sqrt((overall.mask_x1_px - overall.mask_x0_px) * (overall.mask_y1_px - overall.mask_y0_px) / 150)
    assert max(float(first[5]) - float(first[3]), float(first[6]) - float(first[4])) == pytest.approx(step, abs=0.02)


# -------------------------------------------------------------------------------------------- MOTChallenge


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::FutureWarning")
def test_mot_file_loads_in_py_motmetrics_with_its_sidecar(sample_run):
    mm = pytest.importorskip("motmetrics")
    path, sidecar = export_run(sample_run, "mot")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # motmetrics 1.4 warns under pandas 3 (tuple arithmetic)
        table = mm.io.loadtxt(str(path), fmt="mot15-2D")
    foas, _ = all_foas(sample_run)
    assert list(table.index.names) == ["FrameId", "Id"] and len(table) == len(foas)
    assert table.index.get_level_values("FrameId").min() == 1  # MOT frames start at 1
    ordered = foas.sort_values(["frame", "foa_id"], ignore_index=True)
    assert (table.index.get_level_values("FrameId").to_numpy() == ordered["frame"].to_numpy() + 1).all()
    assert (table.index.get_level_values("Id").to_numpy() == ordered["foa_id"].to_numpy()).all()
    centre_x = table["X"].to_numpy() + table["Width"].to_numpy() / 2
    unclipped = table["Width"].to_numpy() > table["Width"].max() - 1e-6
    assert np.allclose(centre_x[unclipped], ordered["x_px"].to_numpy()[unclipped], atol=0.011)
    assert np.allclose(table["Confidence"].to_numpy(), ordered["saliency"].to_numpy(), atol=1e-6)
    extra = pd.read_csv(sidecar)
    assert list(extra.columns) == MOT_SIDECAR.header and len(extra) == len(table)
    assert (extra["frame"].to_numpy() == extra["video_frame"].to_numpy() + 1).all()
    assert (extra["removed"].to_numpy() == ordered["removed"].to_numpy()).all()


def test_mot_rows_follow_the_format(fixture_run, tmp_path):
    path, _ = export_run(fixture_run, "mot", tmp_path / "dive.txt")
    for line in path.read_text().splitlines():
        fields = line.split(",")
        assert len(fields) == 10
        frame, ident = int(fields[0]), int(fields[1])
        left, top, width, height, conf = map(float, fields[2:7])
        assert frame >= 1 and ident >= 0 and width > 0 and height > 0 and 0 <= conf <= 1 and left >= 1 and top >= 1
        assert fields[7:] == ["-1", "-1", "-1"]
    assert (tmp_path / "dive.mot.extra.csv").is_file()


# ------------------------------------------------------------------------------------------------- Parquet


def test_parquet_files_have_the_rows_of_the_csvs(sample_run, tmp_path):
    written = export_run(sample_run, "parquet", tmp_path / "pq")
    assert [p.name for p in written] == ["foas.parquet", "overall.parquet", "removed.parquet"]
    run = load_run(sample_run)
    for path, schema in zip(written, (FOAS, OVERALL, REMOVED), strict=True):
        table = pd.read_parquet(path)
        assert table.columns[0] == "segment" and set(schema.header) <= set(table.columns)
        csvs = pd.concat([pd.read_csv(sample_run / f"segment_{k}" / schema.file_name, keep_default_na=False,
                                      na_values=[""]).assign(segment=k) for k in run.segments], ignore_index=True)
        assert len(table) == len(csvs) > 0
        for column in schema.header:
            got, want = table[column].to_numpy(), csvs[column].to_numpy()
            if column == "status":
                assert (got == want).all()
            else:
                assert np.allclose(got.astype(float), want.astype(float), equal_nan=True), column
        assert (table["segment"].to_numpy() == csvs["segment"].to_numpy()).all()


def test_exports_are_byte_identical_when_repeated(fixture_run, tmp_path):
    for fmt in ("viame", "mot", "parquet"):
        first = [p.read_bytes() for p in export_run(fixture_run, fmt, tmp_path / f"a_{fmt}")]
        second = [p.read_bytes() for p in export_run(fixture_run, fmt, tmp_path / f"a_{fmt}")]
        assert first == second


# ----------------------------------------------------------------------------------------------- the command


def test_export_writes_all_three_formats_for_the_sample(sample_run):
    for fmt, names in (("viame", ["tracks.viame.csv"]), ("mot", ["tracks.mot.txt", "tracks.mot.extra.csv"]),
                       ("parquet", ["foas.parquet", "overall.parquet", "removed.parquet"])):
        result = runner.invoke(app, ["export", str(sample_run), "--format", fmt])
        assert result.exit_code == 0, result.output
        assert [Path(line).name for line in result.stdout.splitlines()] == names
        assert result.stderr == ""  # one run: no progress line


def test_several_runs_go_to_one_folder_each_with_progress(fixture_run, sample_run, tmp_path):
    result = runner.invoke(app, ["export", str(fixture_run), str(sample_run), "-f", "viame", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.csv")) == [
        "reef_approach/tracks.viame.csv", "run/tracks.viame.csv"]
    assert "export viame  2/2 runs" in result.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["-f", "kml"], "'kml' is not one of 'viame', 'mot', 'parquet'"),
    (["-f", "mot", "--box", "0"], "--box must be a positive number"),
    ([], "Missing option '--format'"),
])
def test_bad_options_are_usage_errors(fixture_run, args, message):
    result = runner.invoke(app, ["export", str(fixture_run), *args])
    assert result.exit_code == 2 and message in result.stderr and result.stdout == ""


def test_a_folder_that_is_not_a_run_fails_with_one_line_and_json_says_so(tmp_path, fixture_run):
    result = runner.invoke(app, ["export", str(tmp_path / "nope"), "-f", "mot"])
    assert result.exit_code == 1 and result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("pgv: error:")
    result = runner.invoke(app, ["export", str(tmp_path / "nope"), str(fixture_run), "-f", "mot", "--json", "-q",
                                 "-o", str(tmp_path / "out")])
    assert result.exit_code == 1
    summary = json.loads(result.stdout)
    assert [r["status"] for r in summary["runs"]] == ["failed", "ok"] and summary["runs"][0]["error"]
