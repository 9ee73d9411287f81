"""The name of a dive's truth file, apart from the truth reader so that finding it imports nothing."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["truth_path_for"]


def truth_path_for(video: str | os.PathLike[str]) -> Path:
    """The truth file beside a video: ``DIVE.mp4`` -> ``DIVE.truth.json``."""
    path = Path(video)
    return path.with_name(f"{path.stem}.truth.json")
