"""The report pages and the overlay in a real headless browser: Debian's chromium driven by Playwright.

``make test`` installs chromium where it can (``make browser``); these tests skip, saying why, where it is missing.
Checked: each page loads with no console error, every ``<img>`` has loaded (``naturalWidth > 0``), and the overlay's
``<video>`` can play (``readyState >= 2``, HAVE_CURRENT_DATA: the browser decoded a frame of the H.264 stream).
"""

import os
import shutil
from pathlib import Path
from urllib.parse import urlparse
from urllib.request import url2pathname

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.synthetic.truth import truth_path_for
from pgv.video.encode import H264Writer

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "reef_approach.mp4"
CHROMIUM = Path(os.environ.get("PGV_CHROMIUM", "/usr/bin/chromium"))
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run"]
runner = CliRunner()

sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not CHROMIUM.is_file(), reason=f"no headless browser: {CHROMIUM} is missing "
                       "(make browser installs Debian's chromium as root)"),
]


def cut(video: Path, out: Path, frames: int) -> Path:
    """The first ``frames`` frames of ``video`` as an H.264 clip, with the dive's truth file beside it."""
    capture = cv2.VideoCapture(str(video))
    fps = capture.get(cv2.CAP_PROP_FPS)
    width, height = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    with H264Writer(out, fps, width, height) as writer:
        for _ in range(frames):
            ok, image = capture.read()
            assert ok
            writer.write(image)
    capture.release()
    shutil.copy(truth_path_for(video), truth_path_for(out))
    return out


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """``pgv batch --plot --overlay`` over a short dive: the batch's index and the dive's run report."""
    root = tmp_path_factory.mktemp("pages")
    archive = root / "archive"
    archive.mkdir()
    cut(SAMPLE, archive / "dive b & <c>.mp4", 24)  # a name that must be escaped and percent-encoded
    result = runner.invoke(app, ["batch", str(archive), "-o", str(root / "batch"), "--plot", "--overlay", "-j", "1",
                                 "-q"])
    assert result.exit_code == 0, result.output
    return root / "batch" / "dive b & <c>" / "report.html", root / "batch" / "index.html"


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        try:
            chromium = playwright.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS, headless=True)
        except Exception as exc:  # a chromium that cannot start here (missing libraries): say so and skip
            pytest.skip(f"chromium at {CHROMIUM} did not start: {str(exc).splitlines()[0]}")
        yield chromium
        chromium.close()


def open_page(browser, path: Path):
    """Load ``path``; return the page and the console errors and page errors seen while it loaded."""
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors: list[str] = []
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on("requestfailed", lambda request: errors.append(f"failed to load {request.url}"))
    page.goto(path.as_uri(), wait_until="load")
    return page, errors


def images(page) -> list[tuple[str, int]]:
    return page.evaluate("Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth])")


def test_the_run_report_loads_with_every_figure_and_a_playable_overlay(browser, pages):
    report, _ = pages
    page, errors = open_page(browser, report)
    shown = images(page)
    assert len(shown) == 3 * 5 + 2  # Fig. 5-9 of each segment, overall perceptibility, servo
    assert all(width > 0 for _, width in shown), shown
    page.wait_for_function("document.getElementById('overlay').readyState >= 2", timeout=20_000)
    assert page.evaluate("document.getElementById('overlay').videoWidth") == 640
    assert "frames analyzed" in page.inner_text("body")
    assert errors == []
    page.close()


def test_the_batch_index_loads_and_links_every_dive(browser, pages):
    _, index = pages
    page, errors = open_page(browser, index)
    rows = page.evaluate("Array.from(document.querySelectorAll('table tr')).slice(1).map(r => r.cells[0].innerText)")
    assert rows == ["dive b & <c>.mp4"]
    shown = images(page)
    assert len(shown) == 1 and all(width > 0 for _, width in shown), shown  # the dive's perceptibility thumbnail
    links = set(page.evaluate("Array.from(document.links).map(a => a.href).filter(h => h.endsWith('report.html'))"))
    assert len(links) == 1
    assert errors == []
    for link in links:  # every dive's report opens, with its figures and its overlay
        report, report_errors = open_page(browser, Path(url2pathname(urlparse(link).path)))
        assert all(width > 0 for _, width in images(report)) and len(images(report)) == 17
        report.wait_for_function("document.getElementById('overlay').readyState >= 2", timeout=20_000)
        assert report_errors == []
        report.close()
    page.close()


def test_an_mp4v_overlay_does_not_play_which_is_why_pgv_writes_h264(browser, tmp_path):
    """The check above can fail: a browser does not decode MPEG-4 Part 2 (the old overlay's codec)."""
    from pgv.video.source import VideoWriter

    with VideoWriter(tmp_path / "old.mp4", 10.0, 64, 48) as writer:
        for i in range(10):
            writer.write(np.full((48, 64, 3), 20 * i, np.uint8))
    page_path = tmp_path / "old.html"
    page_path.write_text('<!DOCTYPE html><video id="v" src="old.mp4" muted preload="auto"></video>')
    page, _ = open_page(browser, page_path)
    page.wait_for_function("document.getElementById('v').error !== null || "
                           "document.getElementById('v').readyState >= 2", timeout=20_000)
    assert page.evaluate("document.getElementById('v').readyState") < 2
    page.close()
