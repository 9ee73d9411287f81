"""Defaults of the evaluation (``pgv evaluate``), apart from the code that uses them so that the command line can show
them without importing numpy."""

__all__ = ["DEFAULT_HORIZON_FRAMES", "DEFAULT_SWITCH_TOLERANCE_PX", "DEFAULT_VELOCITY_WINDOW"]

#: ``K`` of "leaves the field of view within K frames", video frames (0.5 s at 20 frames/s).
DEFAULT_HORIZON_FRAMES = 10
#: Jump between consecutive reports of an id that counts as an identity switch, pixels: half the FOAs' minimum
#: spacing (``TrackingParams.min_spacing_px`` = 16 px), so a jump that lands nearer another FOA's place counts.
DEFAULT_SWITCH_TOLERANCE_PX = 8.0
#: Reports of an id over which the velocity predictor differentiates its positions: smooths a superpixel
#: centroid's jitter while following a turn within a few frames.
DEFAULT_VELOCITY_WINDOW = 3
