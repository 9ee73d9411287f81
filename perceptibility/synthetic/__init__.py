"""Synthetic reef dives with ground truth (SPEC §10): pure rendering, arrays in, arrays and dataclasses out.

Read in the order a frame is made: geometry (pose -> homography, plane <-> pixel) -> trajectory (poses over the
dive) -> noise (fractal fields) -> scene (the procedural reef and its target) -> texture (clipmap levels ->
camera view) -> water (attenuation, backscatter, caustics) -> snow (marine snow) -> sensor (exposure, noise, tone)
-> render (the renderer and the dive simulator). Files (video, truth JSON) are written by ``reports``.
"""

from perceptibility.synthetic.geometry import (
    CameraPose,
    backproject_pixels,
    clip_plane_polygon,
    depth_at_centre,
    depth_at_pixels,
    pixel_footprint,
    plane_range_map,
    plane_to_image_homography,
    project_plane_points,
    rotation_matrix,
)
from perceptibility.synthetic.render import (
    DiveRenderer,
    DiveSimulator,
    FrameTruth,
    SimulatedFrame,
    SimulationParams,
)
from perceptibility.synthetic.scene import ReefScene, SceneParams
from perceptibility.synthetic.sensor import SensorParams
from perceptibility.synthetic.snow import SnowParams
from perceptibility.synthetic.texture import ClipmapTexture
from perceptibility.synthetic.trajectory import Trajectory, TrajectoryParams
from perceptibility.synthetic.water import WaterParams

__all__ = [
    "CameraPose",
    "ClipmapTexture",
    "DiveRenderer",
    "DiveSimulator",
    "FrameTruth",
    "ReefScene",
    "SceneParams",
    "SensorParams",
    "SimulatedFrame",
    "SimulationParams",
    "SnowParams",
    "Trajectory",
    "TrajectoryParams",
    "WaterParams",
    "backproject_pixels",
    "clip_plane_polygon",
    "depth_at_centre",
    "depth_at_pixels",
    "pixel_footprint",
    "plane_range_map",
    "plane_to_image_homography",
    "project_plane_points",
    "rotation_matrix",
]
