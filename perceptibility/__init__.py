"""pgv's method (``pgv.perceptibility``): the paper's computation, pure: arrays in, arrays and dataclasses out.

Read in the order the data flows: camera -> jacobian -> measure -> hull / classify -> attention / superpixels ->
tracking -> mask -> servo -> pipeline; ``params`` owns every default. No file, video or plotting here: this
package imports numpy, scipy and OpenCV only (docs/design.md, "Layout"). Names are imported when first used, so
``import pgv.perceptibility`` is free.
"""

if __name__ != "pgv.perceptibility":  # this folder installs as pgv.perceptibility; a second copy would split state
    raise ImportError(f"the folder behind {__name__!r} is the package pgv.perceptibility: import it by that name")

from pgv._lazy import lazy_exports

_EXPORTS = {
    "DEFAULT_HFOV_DEG": "camera",
    "Camera": "camera",
    "TASKS": "jacobian",
    "interaction_matrix": "jacobian",
    "perceptibility": "measure",
    "overall_perceptibility": "measure",
    "individual_perceptibility": "measure",
    "leave_one_out": "measure",
    "greedy_select": "measure",
    "hull_vertices": "hull",
    "hull_centre": "hull",
    "RULES": "classify",
    "STATUSES": "classify",
    "Classification": "classify",
    "classify_vertices": "classify",
    "saliency_map": "attention",
    "Candidates": "superpixels",
    "find_candidates": "superpixels",
    "FoaSet": "tracking",
    "FoaTracker": "tracking",
    "MaskSchedule": "mask",
    "Segment": "mask",
    "PDServo": "servo",
    "PitchServo": "servo",
    "ServoError": "servo",
    "YawServo": "servo",
    "servo_error": "servo",
    "Analyzer": "pipeline",
    "FrameResult": "pipeline",
    "AnalysisParams": "params",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
