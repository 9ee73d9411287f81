"""Synthetic reef dives with ground truth (design §10): pure rendering, arrays in, arrays and dataclasses out.

Read in the order a frame is made: geometry (pose -> homography, plane <-> pixel) -> trajectory (poses over the
dive) -> noise (fractal fields) -> scene (the procedural reef and its target) -> texture (clipmap levels -> camera
view) -> water (attenuation, backscatter, caustics) -> snow (marine snow) -> sensor (exposure, noise, tone) ->
render (the renderer and the dive simulator). Files: the truth file and the dive's video are written by
:mod:`pgv.synthetic.truth`.
"""

from pgv.synthetic.geometry import (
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
from pgv.synthetic.render import (
    DiveRenderer,
    DiveSimulator,
    FrameTruth,
    SimulatedFrame,
    SimulationParams,
)
from pgv.synthetic.scene import ReefScene, SceneParams
from pgv.synthetic.sensor import SensorParams
from pgv.synthetic.snow import SnowParams
from pgv.synthetic.texture import ClipmapTexture
from pgv.synthetic.trajectory import Trajectory, TrajectoryParams
from pgv.synthetic.water import WaterParams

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
