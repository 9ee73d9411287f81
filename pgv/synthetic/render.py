"""Simulated dives: the renderer (one frame from any pose) and the simulator (a whole open-loop dive).

:class:`DiveRenderer` composes the reef texture (:mod:`.texture`), the water (:mod:`.water`), marine snow
(:mod:`.snow`) and the sensor (:mod:`.sensor`); :meth:`DiveRenderer.render` is a pure function of the pose and
the time, so a closed-loop driver can choose each pose from what the previous frames showed.
:class:`DiveSimulator` renders the frames of :class:`SimulationParams` along a :class:`.trajectory.Trajectory`
and gives each its ground truth (:class:`FrameTruth`).

Random streams: every component draws from ``numpy.random.default_rng([seed, stream])`` with its own
stream number, so the same parameters give the same dive, and changing, say, the water or the sway leaves the
reef unchanged (the frame width does change it, through the clipmap level size).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.camera import DEFAULT_HFOV_DEG, Camera
from pgv.synthetic.geometry import (
    CameraPose,
    clip_plane_polygon,
    depth_at_centre,
    pixel_footprint,
    plane_range_map,
    plane_to_image_homography,
)
from pgv.synthetic.scene import ReefScene, SceneParams, level_size_for
from pgv.synthetic.sensor import Sensor, SensorParams
from pgv.synthetic.snow import MarineSnow, SnowParams
from pgv.synthetic.trajectory import Trajectory, TrajectoryParams
from pgv.synthetic.water import Water, WaterParams

__all__ = ["DiveRenderer", "DiveSimulator", "FrameTruth", "SimulatedFrame", "SimulationParams"]

#: Random stream numbers (see the module docstring).
_SCENE, _TRAJECTORY, _WATER, _SNOW, _SENSOR, _FRAME_NOISE = range(1, 7)
#: Largest frame side accepted, pixels.
MAX_SIDE_PX = 4096


@dataclass(frozen=True)
class SimulationParams:
    """Everything that defines a simulated dive; the same parameters give the same frames and truth.

    Parameters
    ----------
    seed : int
        Seed of every random stream (non-negative).
    width, height : int
        Frame size, pixels; even (the video encoder works on 2 × 2 chroma blocks), 16 to ``MAX_SIDE_PX``.
    fps : float
        Frame rate; frame ``i`` is at ``i / fps`` seconds and there are ``round(duration_s · fps)`` frames.
    hfov_deg : float
        Horizontal field of view: intrinsics ``Camera.from_hfov(width, height, hfov_deg)``.
    scene, trajectory, water, snow, sensor :
        Parameters of the components; ``trajectory.duration_s`` is the length of the dive. A scene without a
        level size gets :func:`.scene.level_size_for` ``(width)``.
    """

    seed: int = 0
    width: int = 640
    height: int = 360
    fps: float = 20.0
    hfov_deg: float = DEFAULT_HFOV_DEG
    scene: SceneParams = field(default_factory=SceneParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    water: WaterParams = field(default_factory=WaterParams)
    snow: SnowParams = field(default_factory=SnowParams)
    sensor: SensorParams = field(default_factory=SensorParams)

    def __post_init__(self) -> None:
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value % 2 or not 16 <= value <= MAX_SIDE_PX:
                raise ValueError(f"{name} must be an even number of pixels in [16, {MAX_SIDE_PX}], got {value!r}")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise ValueError(f"fps must be in (0, 240], got {self.fps!r}")
        if not 1 <= self.hfov_deg <= 150:
            raise ValueError(f"hfov_deg must be in [1, 150] degrees, got {self.hfov_deg!r}")
        if self.scene.level_size_px is None:
            object.__setattr__(self, "scene", replace(self.scene, level_size_px=level_size_for(int(self.width))))
        if self.frame_count < 1:
            raise ValueError(
                f"a dive of {self.trajectory.duration_s} s at {self.fps} frames/s has no frames; make it longer"
            )

    @property
    def frame_count(self) -> int:
        """Number of frames, ``round(duration_s · fps)``."""
        return round(self.trajectory.duration_s * self.fps)

    @property
    def camera(self) -> Camera:
        """Intrinsics of the simulated camera."""
        return Camera.from_hfov(int(self.width), int(self.height), self.hfov_deg)

    def to_dict(self) -> dict:
        """All parameters as nested plain data (tuples become lists), for the truth file."""
        return asdict(self)


@dataclass(frozen=True)
class FrameTruth:
    """Ground truth of one frame.

    Attributes
    ----------
    frame : int
        0-based frame index.
    time_s : float
        ``frame / fps``, seconds.
    pose : CameraPose
    H : (3, 3) ndarray
        Plane-to-image homography (:mod:`.geometry`: its third row gives depth in metres).
    depth_at_centre_m : float
        Depth of the reef along the optical axis at the principal point, metres.
    target_polygon_px : (M, 2) ndarray, float, pixels (x, y)
        Target region's outline clipped to the image; ``(0, 2)`` if out of view.
    """

    frame: int
    time_s: float
    pose: CameraPose
    H: NDArray[np.float64]
    depth_at_centre_m: float
    target_polygon_px: NDArray[np.float64]


@dataclass(frozen=True)
class SimulatedFrame:
    """A rendered frame with its truth."""

    image: NDArray[np.uint8]
    truth: FrameTruth


class DiveRenderer:
    """Renders frames of one reef seen by one camera through one water column.

    Parameters
    ----------
    scene : ReefScene
    camera : Camera
    seed : int
        Seed of the water, snow and sensor streams.
    water, snow, sensor :
        Component parameters.
    """

    def __init__(
        self,
        scene: ReefScene,
        camera: Camera,
        *,
        seed: int = 0,
        water: WaterParams | None = None,
        snow: SnowParams | None = None,
        sensor: SensorParams | None = None,
    ) -> None:
        self.scene = scene
        self.camera = camera
        self.seed = int(seed)
        water = water or WaterParams()
        self.water = Water(water, np.random.default_rng([self.seed, _WATER]))
        self.snow = MarineSnow(snow or SnowParams(), camera, water.turbidity, np.random.default_rng([self.seed, _SNOW]))
        self.sensor = Sensor(
            sensor or SensorParams(), camera.width, camera.height, np.random.default_rng([self.seed, _SENSOR])
        )
        self._snow_light = np.empty((camera.height, camera.width, 3), np.float32)
        self._snow_light[:] = self.water.ambient_bgr * np.float32(self.snow.params.albedo)

    def homography(self, pose: CameraPose) -> NDArray[np.float64]:
        """Plane-to-image homography of ``pose`` for this camera."""
        return plane_to_image_homography(self.camera, pose)

    def render(self, pose: CameraPose, time_s: float) -> NDArray[np.uint8]:
        """The frame the camera sees from ``pose`` at ``time_s`` seconds.

        Deterministic: the same pose, time and renderer give the same pixels (the sensor noise is keyed on the
        time).

        Returns
        -------
        (height, width, 3) ndarray, uint8, BGR

        Raises
        ------
        ValueError
            If ``time_s`` is negative or not finite.
        """
        if not (math.isfinite(time_s) and time_s >= 0):
            raise ValueError(f"time_s must be a non-negative number of seconds, got {time_s!r}")
        cam = self.camera
        H = self.homography(pose)
        H_inv = np.linalg.inv(H)
        codes = self.scene.texture.render(H, cam.width, cam.height)
        albedo = cv2.LUT(codes, self.scene.albedo_lut)
        footprint = float(pixel_footprint(H, cam.centre[None, :])[0])
        light = self.water.illumination(H_inv, cam.width, cam.height, footprint, time_s)
        radiance = self.water.apply(albedo, plane_range_map(H, cam), light)
        snow = self.snow.opacity(pose, time_s)
        if snow is not None:
            alpha = snow.astype(np.float32) * np.float32(1.0 / 255.0)
            radiance = cv2.blendLinear(radiance, self._snow_light, 1.0 - alpha, alpha)
        key = round(time_s * 1e6)
        return self.sensor.capture(radiance, np.random.default_rng([self.seed, _FRAME_NOISE, key]))


class DiveSimulator:
    """An open-loop simulated dive: the reef, the approach and the renderer of :class:`SimulationParams`.

    Parameters
    ----------
    params : SimulationParams
    """

    def __init__(self, params: SimulationParams) -> None:
        self.params = params
        self.camera = params.camera
        self.scene = ReefScene.generate(params.scene, np.random.default_rng([params.seed, _SCENE]))
        self.trajectory = Trajectory(params.trajectory, np.random.default_rng([params.seed, _TRAJECTORY]))
        self.renderer = DiveRenderer(
            self.scene, self.camera, seed=params.seed, water=params.water, snow=params.snow, sensor=params.sensor
        )

    @property
    def frame_count(self) -> int:
        """Number of frames of the dive."""
        return self.params.frame_count

    def truth(self, frame: int, pose: CameraPose) -> FrameTruth:
        """Ground truth of frame ``frame`` seen from ``pose``."""
        cam = self.camera
        H = self.renderer.homography(pose)
        return FrameTruth(
            frame=frame,
            time_s=frame / self.params.fps,
            pose=pose,
            H=H,
            depth_at_centre_m=depth_at_centre(H, cam),
            target_polygon_px=clip_plane_polygon(H, self.scene.target_polygon_m, cam.width, cam.height),
        )

    def frames(self) -> Iterator[SimulatedFrame]:
        """Render the dive, frame by frame, in order."""
        for i in range(self.frame_count):
            time_s = i / self.params.fps
            pose = self.trajectory.pose_at(time_s)
            yield SimulatedFrame(self.renderer.render(pose, time_s), self.truth(i, pose))
