"""pgv's pure core: arrays in, arrays and dataclasses out; no file or video I/O.

Read in the order the data flows: camera -> jacobian -> measure -> hull / classify -> attention ->
tracking -> mask -> servo -> pipeline.
"""

from perceptibility.camera import DEFAULT_HFOV_DEG, Camera
from perceptibility.classify import RULES, STATUSES, Classification, classify_vertices
from perceptibility.hull import hull_centre, hull_vertices
from perceptibility.jacobian import TASKS, interaction_matrix
from perceptibility.measure import (
    greedy_select,
    individual_perceptibility,
    leave_one_out,
    overall_perceptibility,
    perceptibility,
)
from perceptibility.servo import PDServo, PitchServo, ServoError, YawServo, servo_error

__all__ = [
    "DEFAULT_HFOV_DEG",
    "RULES",
    "STATUSES",
    "TASKS",
    "Camera",
    "Classification",
    "PDServo",
    "PitchServo",
    "ServoError",
    "YawServo",
    "classify_vertices",
    "greedy_select",
    "hull_centre",
    "hull_vertices",
    "individual_perceptibility",
    "interaction_matrix",
    "leave_one_out",
    "overall_perceptibility",
    "perceptibility",
    "servo_error",
]
