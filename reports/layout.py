"""The names in a run folder (docs/design.md §8): the one place that says what each file and folder is called.

Imports nothing but typing, so that the command line can name these files in its help without loading the writers::

    RUN/run.json                 MANIFEST_NAME
    RUN/segment_<k>/*.csv        segment_dir_name(k), the tables of pgv.reports.tables
    RUN/figures/                 FIGURES_DIR, in FIGURE_FORMATS
    RUN/overlay.mp4              OVERLAY_NAME
    RUN/evaluation.json          EVALUATION_NAME
    RUN/report.html              REPORT_NAME (and BATCH/index.html, INDEX_NAME)
    RUN/tracks.viame.csv         VIAME_NAME, written by pgv export
    RUN/tracks.mot.txt           MOT_NAME, and its sidecar MOT_SIDECAR_NAME
    RUN/parquet/*.parquet        PARQUET_DIR
"""

from typing import Literal, get_args

__all__ = [
    "EVALUATION_NAME", "EXPORT_FORMATS", "FIGURES_DIR", "FIGURE_FORMATS", "INDEX_NAME", "MANIFEST_NAME", "MOT_NAME",
    "MOT_SIDECAR_NAME",
    "OVERLAY_NAME", "PARQUET_DIR", "REPORT_NAME", "VIAME_NAME", "ExportFormat",
    "segment_dir_name",
]

MANIFEST_NAME = "run.json"
FIGURES_DIR = "figures"
FIGURE_FORMATS = ("png", "svg")
OVERLAY_NAME = "overlay.mp4"
EVALUATION_NAME = "evaluation.json"
REPORT_NAME = "report.html"
INDEX_NAME = "index.html"
VIAME_NAME = "tracks.viame.csv"
MOT_NAME = "tracks.mot.txt"
MOT_SIDECAR_NAME = "tracks.mot.extra.csv"
PARQUET_DIR = "parquet"
#: The formats of pgv export, each named by the tool that reads it.
ExportFormat = Literal["viame", "mot", "parquet"]
EXPORT_FORMATS: tuple[str, ...] = get_args(ExportFormat)


def segment_dir_name(segment: int) -> str:
    """Folder name of a 1-based segment: ``segment_<k>``."""
    return f"segment_{segment}"
