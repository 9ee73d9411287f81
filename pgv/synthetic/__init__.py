"""Synthetic reef dives with ground truth (design §10): pure rendering, arrays in, arrays and dataclasses out.

Read in the order a frame is made: geometry (pose -> homography, plane <-> pixel) -> trajectory (poses over the
dive) -> noise (fractal fields) -> scene (the procedural reef and its target) -> texture (clipmap levels -> camera
view) -> water (attenuation, backscatter, caustics) -> snow (marine snow) -> sensor (exposure, noise, tone) ->
render (the renderer and the dive simulator). Files: the truth file and the dive's video are written by
:mod:`pgv.synthetic.truth`. Names are imported when first used.
"""

from pgv._lazy import lazy_exports

_EXPORTS = {
    "CameraPose": "geometry",
    "backproject_pixels": "geometry",
    "clip_plane_polygon": "geometry",
    "depth_at_centre": "geometry",
    "depth_at_pixels": "geometry",
    "pixel_footprint": "geometry",
    "plane_range_map": "geometry",
    "plane_to_image_homography": "geometry",
    "project_plane_points": "geometry",
    "rotation_matrix": "geometry",
    "DiveRenderer": "render",
    "DiveSimulator": "render",
    "FrameTruth": "render",
    "SimulatedFrame": "render",
    "SimulationParams": "render",
    "ReefScene": "scene",
    "SceneParams": "scene",
    "SensorParams": "sensor",
    "SnowParams": "snow",
    "ClipmapTexture": "texture",
    "Trajectory": "trajectory",
    "TrajectoryParams": "trajectory",
    "WaterParams": "water",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
