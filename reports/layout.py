"""The names in a run folder (docs/design.md §8): the one place that says what each file and folder is called.

Imports nothing, so that the command line can name these files in its help without loading the writers::

    RUN/run.json                 MANIFEST_NAME
    RUN/segment_<k>/*.csv        segment_dir_name(k), the tables of pgv.reports.tables
    RUN/figures/                 FIGURES_DIR, in FIGURE_FORMATS
    RUN/overlay.mp4              OVERLAY_NAME
    RUN/evaluation.json          EVALUATION_NAME
"""

__all__ = ["EVALUATION_NAME", "FIGURES_DIR", "FIGURE_FORMATS", "MANIFEST_NAME", "OVERLAY_NAME", "segment_dir_name"]

MANIFEST_NAME = "run.json"
FIGURES_DIR = "figures"
FIGURE_FORMATS = ("png", "svg")
OVERLAY_NAME = "overlay.mp4"
EVALUATION_NAME = "evaluation.json"


def segment_dir_name(segment: int) -> str:
    """Folder name of a 1-based segment: ``segment_<k>``."""
    return f"segment_{segment}"
