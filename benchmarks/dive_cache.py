"""Generated benchmark dives, rendered once by ``pgv simulate`` and cached by their parameters.

A 20 s 720p dive takes about a minute to render, so the benchmarks keep what they render in a cache folder
(``$PGV_BENCH_CACHE``, default ``<tmp>/pgv-bench``) under a name that spells out every parameter and the pgv
version; ``pgv simulate`` writes atomically, so an interrupted render leaves nothing that looks complete.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from pgv._version import __version__
from pgv.synthetic.truth import truth_path_for

__all__ = ["DEFAULT_CACHE", "cached_dive"]

#: Where rendered dives are kept unless ``$PGV_BENCH_CACHE`` says otherwise.
DEFAULT_CACHE = Path(os.environ.get("PGV_BENCH_CACHE", Path(tempfile.gettempdir()) / "pgv-bench"))


def cached_dive(
    width: int, height: int, duration_s: float, *, fps: float = 20.0, seed: int = 3, cache: Path = DEFAULT_CACHE
) -> tuple[Path, Path]:
    """The video and truth of a ``pgv simulate`` dive with these parameters, rendered on first use.

    Parameters
    ----------
    width, height : int
        Frame size, pixels (even).
    duration_s : float
        Length of the dive, seconds.
    fps : float
        Frame rate, frames per second.
    seed : int
        Simulation seed.
    cache : Path
        Cache folder.

    Returns
    -------
    (Path, Path)
        The ``.mp4`` and its ``.truth.json``.
    """
    video = cache / f"dive_{width}x{height}_{duration_s:g}s_{fps:g}fps_seed{seed}_pgv{__version__}.mp4"
    truth = truth_path_for(video)
    if not (video.is_file() and truth.is_file()):
        cache.mkdir(parents=True, exist_ok=True)
        print(f"rendering {video.name} into {cache} (once) ...", file=sys.stderr, flush=True)
        command = [sys.executable, "-m", "pgv", "simulate", "--out", str(video), "--seed", str(seed),
                   "--duration", f"{duration_s:g}", "--fps", f"{fps:g}", "--size", f"{width}x{height}", "--quiet"]
        subprocess.run(command, check=True)
    return video, truth
