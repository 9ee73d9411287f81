"""Tampered inputs (design §8, §11): a run folder or a truth file edited by hand or damaged is refused with one line
naming the file and the field, before anything is written; never an internal error, never a number computed from it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from run_fixture import FixtureSpec, build_run
from test_evaluate_cli import _build_run, _truth
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.errors import InputError
from pgv.reports.manifest import MANIFEST_NAME
from pgv.synthetic.truth import read_truth, write_truth

runner = CliRunner()
SMALL = FixtureSpec(frames_per_segment=6, width=160, height=120, n_blobs=300)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_run(tmp_path_factory.mktemp("pristine") / "run", spec=SMALL)


def edit_manifest(change: Callable[[dict[str, Any]], None]) -> Callable[[Path], str]:
    def tamper(run: Path) -> str:
        path = run / MANIFEST_NAME
        manifest = json.loads(path.read_text(encoding="utf-8"))
        change(manifest)
        path.write_text(json.dumps(manifest), encoding="utf-8")
        return str(path)
    return tamper


def edit_cell(table: str, column: str, row: int, value: str, segment: int = 2) -> Callable[[Path], str]:
    """Set one cell of ``segment_<k>/<table>`` (row counted from 1, after the header)."""
    def tamper(run: Path) -> str:
        path = run / f"segment_{segment}" / table
        with open(path, encoding="utf-8", newline="") as fh:
            lines = fh.read().split("\r\n")
        header = lines[0].split(",")
        cells = lines[row].split(",")
        cells[header.index(column)] = value
        lines[row] = ",".join(cells)
        path.write_text("\r\n".join(lines), encoding="utf-8", newline="")
        return str(path)
    return tamper


def _pop(*keys: str) -> Callable[[dict[str, Any]], None]:
    def change(m: dict[str, Any]) -> None:
        node = m
        for k in keys[:-1]:
            node = node[k]
        del node[keys[-1]]
    return change


def _set(value: object, *keys: str | int) -> Callable[[dict[str, Any]], None]:
    def change(m: dict[str, Any]) -> None:
        node: Any = m
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return change


TAMPERED = {
    "string-in-a-numeric-column": (edit_cell("overall.csv", "perceptibility", 3, "abc"),
                                   "column perceptibility, row 3: 'abc' is not a number or empty"),
    "infinite-float": (edit_cell("foas.csv", "perceptibility", 1, "inf"),
                       "column perceptibility, row 1: 'inf' is not a number or empty"),
    "pixel-far-outside-the-image": (edit_cell("foas.csv", "x_px", 1, "1e308"),
                                    "column x_px, row 1: '1e308' is not a number within ±1600 px or empty"),
    "fraction-in-an-integer-column": (edit_cell("foas.csv", "foa_id", 2, "1.5"),
                                      "column foa_id, row 2: '1.5' is not an integer"),
    "empty-integer": (edit_cell("overall.csv", "frame", 1, ""), "column frame, row 1: '' is not an integer"),
    "boolean-that-is-not-0-or-1": (edit_cell("foas.csv", "is_vertex", 1, "2"),
                                   "column is_vertex, row 1: '2' is not 0 or 1"),
    "missing-camera-cx": (edit_manifest(_pop("camera", "cx")), "camera.cx is missing"),
    "string-camera-cy": (edit_manifest(_set("centre", "camera", "cy")), "camera.cy must be a number, got 'centre'"),
    "non-integer-segment-index": (edit_manifest(_set("2a", "segments", 1, "index")),
                                  "segments[1].index must be a positive integer, got '2a'"),
    "fractional-segment-index": (edit_manifest(_set(1.5, "segments", 1, "index")),
                                 "segments[1].index must be a positive integer, got 1.5"),
    "boolean-segment-index": (edit_manifest(_set(True, "segments", 0, "index")),
                              "segments[0].index must be a positive integer, got True"),
    "segment-twice": (edit_manifest(_set(1, "segments", 1, "index")), "segments[1].index 1 appears twice"),
    "segments-not-a-list": (edit_manifest(_set({}, "segments")), "segments must be a non-empty list"),
    "missing-camera-fx": (edit_manifest(_pop("camera", "fx")), "camera.fx is missing"),
    "parameters-not-an-object": (edit_manifest(_set("rot2", "parameters")), "parameters is not an object"),
    "no-video-name": (edit_manifest(lambda m: m["input"].update(name="", path="")), "input.name is missing"),
    "width-zero": (edit_manifest(_set(0, "input", "width")), "input.width must be a positive integer, got 0"),
    "camera-not-an-object": (edit_manifest(_set([], "camera")), "camera is missing or not an object"),
    "unknown-format": (edit_manifest(_set(2, "format")), "format 2 is not the manifest format this pgv reads (1)"),
    "no-format": (edit_manifest(_pop("format")), "format None is not the manifest format this pgv reads (1)"),
    "deep-nesting": (lambda run: (run / MANIFEST_NAME).write_text("[" * 100_000 + "]" * 100_000) and "",
                     "unreadable manifest (JSON nested too deeply)"),
}


@pytest.mark.parametrize(("tamper", "message"), TAMPERED.values(), ids=TAMPERED.keys())
@pytest.mark.parametrize("command", ["plot", "evaluate"])
def test_a_tampered_run_folder_is_one_line_and_no_output(pristine, tmp_path, tamper, message, command):
    run = tmp_path / "run"
    shutil.copytree(pristine, run)
    tamper(run)
    args = ["plot", str(run)] if command == "plot" else ["evaluate", str(run), str(tmp_path / "none.truth.json")]
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    [line] = result.stderr.splitlines()
    assert line.startswith("pgv: error: ") and message in line, line
    assert not (run / "figures").exists() or not any((run / "figures").iterdir())
    assert not (run / "evaluation.json").exists()


def test_values_too_large_to_draw_are_one_line_not_warnings(pristine, tmp_path, capfd):
    """A perceptibility of 1e308 is a number, but drawing it overflows: one line naming the figure, no figure, no
    numpy warning on stderr."""
    run = tmp_path / "run"
    shutil.copytree(pristine, run)
    edit_cell("overall.csv", "perceptibility", 1, "1e308", segment=1)(run)
    # segment 1's five figures are drawn (to temporary files) before the whole-run figure that overflows
    result = runner.invoke(app, ["plot", str(run), "--quiet", "--segments", "1"])
    assert result.exit_code == 1
    [line] = result.stderr.splitlines()
    assert line.startswith(f"pgv: error: {run}: cannot draw overall_perceptibility.png: ") and "overflow" in line, line
    assert "Warning" not in capfd.readouterr().err
    assert not any((run / "figures").iterdir())


@pytest.fixture(scope="module")
def truth_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("truth") / "dive.truth.json"
    write_truth(path, _truth())
    return path


def _edit_truth(path: Path, out: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    doc = json.loads(path.read_text(encoding="utf-8"))
    change(doc)
    out.write_text(json.dumps(doc), encoding="utf-8")
    return out


TRUTHS = {
    "nan-in-H": (_set(float("nan"), "frames", 7, "H", 1, 2), "frames[7].H must be finite"),
    "huge-in-time": (lambda d: d["frames"][3].update(time_s=1e999), "frames[3].time_s must be finite"),
    "string-in-position": (_set("deep", "frames", 2, "position_m", 0), "frames[2].position_m must be numbers"),
    "H-of-the-wrong-shape": (_set([[1, 0], [0, 1]], "frames", 0, "H"), "frames[0].H must be numbers of shape (3, 3)"),
    "frame-missing-a-field": (_pop("frames", 4, "yaw_deg"), "frames[4] has no field 'yaw_deg'"),
    "frames-out-of-order": (_set(5, "frames", 4, "frame"), "frames[4].frame is 5, expected 4"),
    "time-going-back": (_set(0.1, "frames", 6, "time_s"), "frames[6].time_s 0.1 is not after the previous frame's"),
    "negative-fps": (_set(-10, "fps"), "fps must be positive"),
    "nan-camera": (_set(float("nan"), "camera", "fx"), "camera.fx must be finite"),
    "fractional-width": (_set(160.5, "camera", "width"), "camera.width must be an integer"),
    "polygon-far-outside-the-image": (_set([[0, 0], [1e300, 0], [0, 1e300]], "frames", 1, "target_polygon_px"),
                                      "frames[1].target_polygon_px has the vertex (1e+300, 0) outside the 160x120 "
                                      "image it is clipped to"),
    "polygon-of-strings": (_set([["a", "b"]], "frames", 1, "target_polygon_px"),
                           "frames[1].target_polygon_px must be a list of points [x, y]"),
}


@pytest.mark.parametrize(("change", "message"), TRUTHS.values(), ids=TRUTHS.keys())
def test_a_tampered_truth_file_names_its_field(truth_file, tmp_path, change, message):
    bad = _edit_truth(truth_file, tmp_path / "bad.truth.json", change)
    with pytest.raises(InputError, match=r"^truth file ") as caught:
        read_truth(bad)
    assert message in str(caught.value)


def test_a_deeply_nested_truth_is_one_line(tmp_path):
    path = tmp_path / "deep.truth.json"
    path.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    with pytest.raises(InputError, match="JSON nested too deeply"):
        read_truth(path)


def test_evaluate_refuses_a_truth_with_nan_rather_than_scoring_it(tmp_path):
    """It was accepted: id switches jumped to 490 per 100 frames."""
    truth = _truth()
    write_truth(tmp_path / "dive.truth.json", truth)
    run = _build_run(tmp_path / "run", truth)
    run = tmp_path / "run" if not isinstance(run, Path) else run
    bad = _edit_truth(tmp_path / "dive.truth.json", tmp_path / "nan.truth.json", _set(float("nan"), "frames", 7, "H",
                                                                                     0, 0))
    result = runner.invoke(app, ["evaluate", str(tmp_path / "run"), str(bad)])
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [f"pgv: error: truth file {bad}: frames[7].H must be finite, got "
                                          f"{_short_h(bad)}"]
    assert not (tmp_path / "run" / "evaluation.json").exists()


def _short_h(path: Path) -> str:
    text = repr(json.loads(path.read_text(encoding="utf-8"))["frames"][7]["H"])
    return text if len(text) <= 60 else text[:57] + "..."
