"""Checking a written video by reading it back (design §8): a run is complete only with outputs that decode.

Encoders do not always report their failures: OpenCV's ``VideoWriter`` ignores a write that fails on a full disk,
and leaves an ``.mp4`` without its index (``moov`` box) that opens as nothing. :func:`verify_video` re-opens the
file with the decoder pgv reads videos with and counts the frames that decode, so a broken file is found before a
manifest calls it an output.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2

from pgv.errors import InputError
from pgv.video.source import opencv_name

__all__ = ["verify_video"]


def verify_video(
    path: str | os.PathLike[str], frames: int, *, width: int | None = None, height: int | None = None
) -> None:
    """Check that the video at ``path`` decodes into exactly ``frames`` frames (of ``width`` x ``height`` if given).

    Parameters
    ----------
    path : path
        A video file just written.
    frames : int
        Frames written to it.
    width, height : int, optional
        Frame size written, pixels.

    Raises
    ------
    InputError
        If the file is missing or empty, does not open as a video, or decodes into another number of frames or
        another size; the message names the file and what is wrong.
    """
    video = Path(path)
    try:
        size = video.stat().st_size
    except OSError as exc:
        raise InputError(f"{video} was not written: {exc.strerror or exc}") from None
    if size == 0:
        raise InputError(f"{video} is empty after writing {frames} frames (is the disk full?)")
    with opencv_name(video) as name:
        cap = cv2.VideoCapture(name, cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened():
            raise InputError(f"{video} does not open as a video after writing {frames} frames (is the disk full?)")
        decoded = 0
        while True:
            ok, image = cap.read()
            if not ok or image is None:
                break
            if (width is not None and image.shape[1] != width) or (height is not None and image.shape[0] != height):
                raise InputError(
                    f"{video}: frame {decoded} is {image.shape[1]}x{image.shape[0]}, {width}x{height} were written"
                )
            decoded += 1
    finally:
        cap.release()
    if decoded != frames:
        raise InputError(f"{video}: {decoded} frames decode of {frames} written (is the disk full?)")
