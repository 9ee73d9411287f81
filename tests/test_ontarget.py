"""The batch summary's on-target fraction: computed from the run and its truth, kept until either changes."""

from __future__ import annotations

import os

import pytest

import pgv.evaluation.ontarget as ontarget


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    from dives import make_run

    return make_run(tmp_path_factory.mktemp("ontarget"), seed=5, duration_s=2.0, width=320, height=180, fps=10.0)


def test_the_fraction_is_kept_until_the_run_or_the_truth_changes(analyzed, monkeypatch):
    run, video, truth = analyzed
    computed = []
    real = ontarget.dive_on_target
    monkeypatch.setattr(ontarget, "dive_on_target", lambda r, v: computed.append(r) or real(r, v))
    cache: dict = {}
    first = ontarget.cached_on_target(cache, run, video)
    assert 0.0 <= first <= 1.0 and len(computed) == 1
    assert ontarget.cached_on_target(cache, run, video) == first and len(computed) == 1  # read no table
    os.utime(truth, ns=(truth.stat().st_atime_ns, truth.stat().st_mtime_ns + 10**9))
    assert ontarget.cached_on_target(cache, run, video) == first and len(computed) == 2  # the truth changed
    assert ontarget.cached_on_target(cache, run, video.with_name("no-truth.mp4")) is None
