"""Generated benchmark dives, rendered once by ``pgv simulate`` and cached by their parameters; longer versions of
short real clips, made once by :func:`cached_long_clip`.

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

__all__ = ["DEFAULT_CACHE", "cached_dive", "cached_long_clip"]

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


def cached_long_clip(
    clip: Path,
    frames: int,
    *,
    size: tuple[int, int] | None = None,
    codec: str | None = None,
    bit_rate: int | None = None,
    cache: Path = DEFAULT_CACHE,
) -> Path:
    """A ``frames``-frame version of a short real ``clip``: its frames forward, then backward, and so on, re-encoded
    once (PyAV) and cached; by default with the clip's own codec, pixel format, frame rate and bit rate.

    A clip of a hundred frames measures mostly a command's fixed start-up; this one has the clip's resolution, texture
    and decoding cost per frame at the length of a dive segment. With ``size``, ``codec`` and ``bit_rate`` it is
    also the same footage as a camera of that kind would record it (e.g. 1920×1080 H.264 at 12 Mbit/s: each frame
    cropped to the aspect ratio of ``size`` about its centre and resized, bicubic). The name records the settings
    and the source's size in bytes and modification time, so an edited clip is made again.

    Parameters
    ----------
    clip : Path
        The real clip (any container and codec PyAV reads).
    frames : int
        Frames of the longer clip.
    size : (int, int), optional
        ``(width, height)`` of the new clip (even numbers); default the clip's.
    codec : str, optional
        FFmpeg encoder (``"libx264"``); default the clip's codec.
    bit_rate : int, optional
        Bits per second; default the clip's.
    cache : Path
        Cache folder.
    """
    import av
    import cv2

    stat = clip.stat()
    tag = "".join(f"_{v}" for v in (size and f"{size[0]}x{size[1]}", codec, bit_rate) if v)
    out = cache / f"{clip.stem}_x{frames}{tag}_{stat.st_size}_{stat.st_mtime_ns}.mp4"
    if out.is_file():
        return out
    cache.mkdir(parents=True, exist_ok=True)
    print(f"making {out.name} into {cache} (once) ...", file=sys.stderr, flush=True)
    with av.open(str(clip)) as source:
        stream = source.streams.video[0]
        codec = codec or stream.codec_context.name
        pix_fmt = "yuv420p" if size is not None else stream.codec_context.pix_fmt
        rate = stream.average_rate
        bit_rate = bit_rate or stream.bit_rate or stream.codec_context.bit_rate
        width, height = size or (stream.width, stream.height)
        fmt = "bgr24" if size is not None else pix_fmt
        images = [frame.to_ndarray(format=fmt) for frame in source.decode(stream)]
    if size is not None:  # crop to the new aspect ratio about the centre, then resize
        h, w = images[0].shape[:2]
        cw, ch = min(w, round(h * width / height)), min(h, round(w * height / width))
        x0, y0 = (w - cw) // 2, (h - ch) // 2
        images = [cv2.resize(im[y0 : y0 + ch, x0 : x0 + cw], (width, height), interpolation=cv2.INTER_CUBIC)
                  for im in images]
    cycle = images + images[-2:0:-1]  # forward then backward: no jump at the turn
    temporary = out.with_name(f".{out.name}.tmp.mp4")
    with av.open(str(temporary), "w") as sink:
        video = sink.add_stream(codec, rate=rate)
        video.width, video.height, video.pix_fmt = width, height, pix_fmt
        if bit_rate:
            video.bit_rate = bit_rate
        for k in range(frames):
            frame = av.VideoFrame.from_ndarray(cycle[k % len(cycle)], format=fmt)
            for packet in video.encode(frame):
                sink.mux(packet)
        for packet in video.encode():
            sink.mux(packet)
    os.replace(temporary, out)
    return out
