"""Figures of a run folder (design §9): every figure for every segment, with data, units and consistent colours."""

import cv2
import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D
from run_fixture import FixtureSpec, build_run

from pgv.errors import InputError, UsageError
from pgv.reports import figures
from pgv.reports.annotate import foa_colour, foa_colour_bgr
from pgv.reports.figures import fig5_frame_index, load_run, plot_run

SEGMENT_STEMS = (
    "fig5_frames",
    "fig6_foa_coordinates",
    "fig7_individual_perceptibility",
    "fig8_removed_vertices_coordinates",
    "fig9_removed_vertices_perceptibility",
)
RUN_STEMS = ("overall_perceptibility", "servo")
#: For the tests that need a run of their own but not the module's full-size one (its many FOA ids and removals).
SMALL = FixtureSpec(frames_per_segment=6, width=160, height=120, n_blobs=300)
SEGMENT_FIGURES = (
    figures.fig5_frame,
    figures.fig6_foa_coordinates,
    figures.fig7_individual_perceptibility,
    figures.fig8_removed_vertices_coordinates,
    figures.fig9_removed_vertices_perceptibility,
)


def expected_names(segments, fmt):
    names = {f"{stem}.{fmt}" for stem in RUN_STEMS}
    for k in segments:
        names |= {f"{stem}_segment_{k}.{'png' if stem == 'fig5_frames' else fmt}" for stem in SEGMENT_STEMS}
    return names


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return build_run(tmp_path_factory.mktemp("fig") / "run")


@pytest.fixture(scope="module")
def run(run_dir):
    return load_run(run_dir)


@pytest.fixture(scope="module")
def written(run_dir):
    return plot_run(run_dir, fmt="png")


def data_points(fig):
    """How many data points the figure's axes draw: finite points of data lines, scatter offsets, varied images.

    Reference lines (axhline, axvline) are in axes coordinates, not data coordinates, and do not count.
    """
    n = 0
    for ax in fig.axes:
        for artist in ax.get_children():
            if isinstance(artist, Line2D) and artist.get_transform() is ax.transData:
                y = np.asarray(artist.get_ydata(), dtype=float)
                n += int(np.isfinite(y).sum())
            elif isinstance(artist, PathCollection):
                n += len(artist.get_offsets())
            elif isinstance(artist, AxesImage):
                n += int(np.asarray(artist.get_array()).std() > 0)
    return n


def test_every_figure_is_written_for_every_segment(run_dir, written):
    assert {p.name for p in written} == expected_names((1, 2, 3), "png")
    assert {p.name for p in (run_dir / "figures").iterdir()} == expected_names((1, 2, 3), "png")


def test_every_png_opens_and_is_not_blank(written):
    for path in written:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        assert image is not None, path
        assert image.shape[0] > 300 and image.shape[1] > 600, path
        assert image.std() > 20, f"{path.name} looks blank"


@pytest.mark.parametrize("build", SEGMENT_FIGURES, ids=lambda f: f.__name__)
@pytest.mark.parametrize("k", [1, 2, 3])
def test_segment_figures_draw_data(run, build, k):
    fig = build(run, k)
    assert data_points(fig) > 0
    assert run.video_name in fig.get_suptitle() and f"segment {k}" in fig.get_suptitle()


@pytest.mark.parametrize("build", [figures.overall_perceptibility, figures.servo], ids=lambda f: f.__name__)
def test_run_figures_draw_every_frame(run, build):
    fig = build(run)
    n_frames = sum(len(s.overall) for s in run.segments.values())
    assert data_points(fig) >= n_frames
    assert run.video_name in fig.get_suptitle()


def test_fig6_draws_one_line_per_foa_id_in_its_colour(run):
    segment = run.segments[2]
    fig = figures.fig6_foa_coordinates(run, 2)
    ids = sorted(segment.foas["foa_id"].unique())
    x_lines = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "-"]
    assert len(x_lines) == len(ids)
    for foa_id, line in zip(ids, x_lines, strict=True):
        assert line.get_color() == foa_colour(foa_id)
        expected = segment.foas.loc[segment.foas["foa_id"] == foa_id, "x_px"].to_numpy()
        np.testing.assert_allclose(line.get_ydata(), expected)


def test_legend_names_a_few_ids_and_counts_the_rest(run):
    fig = figures.fig7_individual_perceptibility(run, 1)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    n_ids = run.segments[1].foas["foa_id"].nunique()
    assert n_ids > 20  # the fixture's literal rule replaces vertices every frame
    assert sum(t.startswith("FOA ") for t in texts) == 12
    assert any(t.startswith(f"+{n_ids - 12} more") for t in texts)


def test_axes_carry_units(run):
    assert "(px$^{2}$)" in figures.fig7_individual_perceptibility(run, 1).axes[0].get_ylabel()  # rot2: m = 2
    assert "(px$^{2}$)" in figures.overall_perceptibility(run).axes[0].get_ylabel()
    fig6 = figures.fig6_foa_coordinates(run, 1)
    assert fig6.axes[0].get_ylabel().endswith("(px)") and fig6.axes[1].get_xlabel() == "time (s)"
    servo = figures.servo(run)
    assert servo.axes[1].get_ylabel().endswith("(rad/s)")


def test_fig8_and_fig9_plot_every_removed_vertex(run):
    removed = run.segments[3].removed
    assert len(removed) > 0
    for build in (figures.fig8_removed_vertices_coordinates, figures.fig9_removed_vertices_perceptibility):
        ax = build(run, 3).axes[0]
        sizes = [len(c.get_offsets()) for c in ax.collections if isinstance(c, PathCollection)]
        assert len(removed) in sizes


def test_palette_is_the_same_for_figures_and_frames():
    for foa_id in range(40):
        r, g, b = foa_colour(foa_id)
        assert foa_colour_bgr(foa_id) == (round(b * 255), round(g * 255), round(r * 255))
    assert len({foa_colour(i) for i in range(18)}) == 18


def test_fig5_shows_the_middle_ok_frame(run):
    segment = run.segments[2]
    ok = segment.overall.loc[segment.overall["status"] == "ok", "frame"].to_list()
    assert len(ok) < len(segment.overall)  # the fixture's occlusion
    assert fig5_frame_index(segment) == ok[len(ok) // 2]
    assert "frame from reef_fixture.mp4" in figures.fig5_frame(run, 2).get_suptitle()


def test_fig5_falls_back_to_a_neutral_canvas_without_the_video(tmp_path):
    run_dir = build_run(tmp_path / "run", spec=SMALL)
    (tmp_path / "reef_fixture.mp4").unlink()
    fig = figures.fig5_frame(load_run(run_dir), 1)
    assert "neutral canvas: video not found" in fig.get_suptitle()
    assert data_points(fig) > 0


def test_svg_format_and_segment_selection(tmp_path):
    run_dir = build_run(tmp_path / "run", spec=SMALL)
    written = plot_run(run_dir, fmt="svg", segments=[2])
    assert {p.name for p in written} == expected_names((2,), "svg")
    svg = (run_dir / "figures" / "servo.svg").read_text(encoding="utf-8")
    assert svg.lstrip().startswith("<?xml") and "<dc:date>" not in svg
    assert not list((run_dir / "figures").glob(".*"))  # no temporary files left


def test_a_segment_not_in_the_run_is_a_usage_error(run_dir):
    with pytest.raises(UsageError, match="no segment 9"):
        plot_run(run_dir, segments=[9])


def test_incomplete_folders_are_input_errors(tmp_path):
    run_dir = build_run(tmp_path / "run", spec=SMALL)
    (run_dir / "segment_2" / "removed.csv").unlink()
    with pytest.raises(InputError, match=r"removed\.csv: missing"):
        plot_run(run_dir)
    (run_dir / "segment_2" / "removed.csv").write_text("frame,time_s\r\n0,0.0\r\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"not a pgv removed\.csv"):
        plot_run(run_dir)


def test_data_points_counts_nothing_on_empty_axes():
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    ax.axhline(0.0)
    ax.axvline(1.0)
    assert data_points(ax.figure) == 0
