"""The outcome of analyzing one video (:class:`RunResult`), in a module that imports nothing heavy.

:func:`pgv.run.analyze_video` returns it; a batch's plan (:mod:`pgv.batch.plan`) makes one for each run it finds
complete, from its manifest alone, so that planning a batch (and a rerun of a finished one) imports neither numpy
nor OpenCV nor the analysis.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """What :func:`analyze_video` did: for the command's summary and ``--json``."""

    video: str
    run_dir: str
    status: str
    frames: int = 0
    seconds: float = 0.0
    fps: float = 0.0
    warnings: list[str] = field(default_factory=list)
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON output."""
        return asdict(self)
