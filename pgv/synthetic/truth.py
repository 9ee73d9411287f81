"""The ground-truth file of a simulated dive (``DIVE.truth.json`` beside ``DIVE.mp4``), and recording a dive.

Format (``"format": "pgv-truth"``, ``"format_version": 1``; UTF-8 JSON, one frame per line):

``generator``
    ``{"program": "pgv simulate", "version": ...}``.
``video``
    File name of the video the truth belongs to (no folder).
``seed``, ``fps``, ``frame_count``
    The dive's seed, frame rate and number of frames (one ``frames`` entry per encoded frame).
``camera``
    Intrinsics: ``width``, ``height`` (pixels), ``f``, ``fx``, ``fy``, ``cx``, ``cy`` (pixels; pixel centres on
    integers, origin top-left), ``hfov_deg``.
``plane``
    ``target_polygon_m``: the target region's outline in reef-plane coordinates (metres, X right, Y down, origin at
    the target centre); ``conventions``: the frames and angles, in words.
``parameters``
    Every simulation parameter (:class:`pgv.synthetic.SimulationParams`), nested; a closed-loop dive
    (``pgv simulate --closed-loop``) adds ``closed_loop``: the vehicle's yaw response and the parameters of the
    pipeline that steered it. Its frames are the flown poses.
``frames``
    One object per frame: ``frame`` (0-based), ``time_s`` (``frame / fps``), ``position_m`` ``[X, Y, Z]`` (camera
    centre; the reef is the plane Z = 0, the camera is at Z < 0), ``yaw_deg``, ``pitch_deg``, ``roll_deg``, ``H``
    (3 × 3, rows; plane metres -> pixels, scaled so that the third homogeneous coordinate is the depth in metres),
    ``depth_at_centre_m`` (depth of the reef along the optical axis at the principal point) and
    ``target_polygon_px`` (the target outline projected and clipped to the image, ``[[x, y], ...]``; empty when
    out of view).

Files are written atomically (:mod:`pgv.atomic`). Numbers are rounded (pixels to 1e-4, metres and degrees to
1e-7, times to 1e-9, ``H`` to 12 significant digits), so the same dive gives byte-identical files.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv._version import __version__
from pgv.atomic import write_text_atomic
from pgv.errors import InputError
from pgv.perceptibility.camera import Camera
from pgv.synthetic import (
    DiveSimulator,
    FrameTruth,
    SimulatedFrame,
    backproject_pixels,
    project_plane_points,
)
from pgv.synthetic.names import truth_path_for
from pgv.video.source import VideoWriter
from pgv.video.verify import verify_video

__all__ = ["FORMAT", "FORMAT_VERSION", "DiveTruth", "read_truth", "record_dive", "truth_path_for", "write_truth"]

FORMAT = "pgv-truth"
FORMAT_VERSION = 1
_CONVENTIONS = (
    "Reef plane Z = 0 of a right-handed world frame, X right and Y down as seen by the camera at rest, Z into the "
    "reef; camera frame x right, y down, z forward; camera-to-world rotation R = Ry(yaw) Rx(pitch) Rz(roll); "
    "positive yaw turns the view right, positive pitch up, positive roll clockwise seen from behind the camera."
)


@dataclass(frozen=True)
class DiveTruth:
    """The ground truth of a dive, as arrays over its ``n`` frames.

    Attributes
    ----------
    camera : Camera
        Intrinsics.
    hfov_deg : float
        Horizontal field of view, degrees.
    fps : float
        Frame rate.
    seed : int
        Seed of the dive.
    video : str
        File name of the video.
    frame : (n,) ndarray, int
    time_s : (n,) ndarray, float, seconds
    position_m : (n, 3) ndarray, float, metres (X, Y, Z)
    yaw_deg, pitch_deg, roll_deg : (n,) ndarray, float, degrees
    H : (n, 3, 3) ndarray, float
        Plane-to-image homographies.
    depth_at_centre_m : (n,) ndarray, float, metres
    target_polygon_px : tuple of n (M_i, 2) ndarrays, float, pixels (x, y)
    target_polygon_m : (M, 2) ndarray, float, metres (X, Y)
    parameters : dict
        Simulation parameters as stored.
    """

    camera: Camera
    hfov_deg: float
    fps: float
    seed: int
    video: str
    frame: NDArray[np.int64]
    time_s: NDArray[np.float64]
    position_m: NDArray[np.float64]
    yaw_deg: NDArray[np.float64]
    pitch_deg: NDArray[np.float64]
    roll_deg: NDArray[np.float64]
    H: NDArray[np.float64]
    depth_at_centre_m: NDArray[np.float64]
    target_polygon_px: tuple[NDArray[np.float64], ...]
    target_polygon_m: NDArray[np.float64]
    parameters: dict[str, Any]

    def __len__(self) -> int:
        return len(self.frame)

    def project(self, frame: int, xy_m: ArrayLike) -> NDArray[np.float64]:
        """Project plane points (N, 2) metres into frame ``frame``: (N, 2) pixels (NaN behind the camera)."""
        return project_plane_points(self.H[frame], xy_m)

    def backproject(self, frame: int, xy_px: ArrayLike) -> NDArray[np.float64]:
        """Back-project pixels (N, 2) of frame ``frame`` onto the reef plane: (N, 2) metres."""
        return backproject_pixels(self.H[frame], xy_px)

    @classmethod
    def from_frames(
        cls,
        frames: Sequence[FrameTruth],
        *,
        camera: Camera,
        fps: float,
        seed: int,
        video: str,
        target_polygon_m: NDArray[np.float64],
        parameters: dict[str, Any],
    ) -> DiveTruth:
        """Stack per-frame truths (:class:`pgv.synthetic.FrameTruth`)."""
        return cls(
            camera=camera,
            hfov_deg=camera.hfov_deg,
            fps=float(fps),
            seed=int(seed),
            video=video,
            frame=np.array([f.frame for f in frames], dtype=np.int64),
            time_s=np.array([f.time_s for f in frames], dtype=float),
            position_m=np.array([f.pose.position_m for f in frames], dtype=float).reshape(-1, 3),
            yaw_deg=np.array([f.pose.yaw_deg for f in frames], dtype=float),
            pitch_deg=np.array([f.pose.pitch_deg for f in frames], dtype=float),
            roll_deg=np.array([f.pose.roll_deg for f in frames], dtype=float),
            H=np.array([f.H for f in frames], dtype=float).reshape(-1, 3, 3),
            depth_at_centre_m=np.array([f.depth_at_centre_m for f in frames], dtype=float),
            target_polygon_px=tuple(np.asarray(f.target_polygon_px, dtype=float).reshape(-1, 2) for f in frames),
            target_polygon_m=np.asarray(target_polygon_m, dtype=float),
            parameters=parameters,
        )


def _round(values: ArrayLike, digits: int) -> list:
    return np.round(np.asarray(values, dtype=float), digits).tolist()


def _sig(value: float) -> float:
    return float(f"{value:.12g}")


def _dump(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, separators=(", ", ": "), allow_nan=False)


def write_truth(path: str | os.PathLike[str], truth: DiveTruth) -> None:
    """Write ``truth`` to ``path`` atomically in the format of the module docstring."""
    cam = truth.camera
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "generator": {"program": "pgv simulate", "version": __version__},
        "video": truth.video,
        "seed": truth.seed,
        "fps": truth.fps,
        "frame_count": len(truth),
        "camera": {**cam.to_dict(), "f": cam.f, "hfov_deg": truth.hfov_deg},
        "plane": {"target_polygon_m": _round(truth.target_polygon_m, 7), "conventions": _CONVENTIONS},
        "parameters": truth.parameters,
    }
    lines = ["{"] + [f"  {_dump(key)}: {_dump(value)}," for key, value in header.items()]
    frames = []
    for i in range(len(truth)):
        entry = {
            "frame": int(truth.frame[i]),
            "time_s": round(float(truth.time_s[i]), 9),
            "position_m": _round(truth.position_m[i], 7),
            "yaw_deg": round(float(truth.yaw_deg[i]), 7),
            "pitch_deg": round(float(truth.pitch_deg[i]), 7),
            "roll_deg": round(float(truth.roll_deg[i]), 7),
            "H": [[_sig(v) for v in row] for row in truth.H[i].tolist()],
            "depth_at_centre_m": round(float(truth.depth_at_centre_m[i]), 7),
            "target_polygon_px": _round(truth.target_polygon_px[i], 4),
        }
        frames.append(f"    {_dump(entry)}")
    lines.append('  "frames": [')
    lines.append(",\n".join(frames))
    lines.append("  ]")
    lines.append("}")
    try:
        write_text_atomic(path, "\n".join(lines) + "\n")
    except OSError as exc:
        raise InputError(f"cannot write truth file {path}: {exc.strerror or exc}") from exc


#: Slack on the image rectangle for a target polygon read back, pixels (the file rounds them to 1e-4 px).
_POLYGON_TOLERANCE_PX = 1e-3


def _finite(path: Path, where: str, value: Any, shape: tuple[int, ...] | None = None, *, positive: bool = False,
            integer: bool = False) -> NDArray[np.float64]:
    """``value`` as a float array of ``shape`` (``(-1, 2)`` allowed), every element finite; else one line naming it."""
    try:
        if isinstance(value, bool) or (isinstance(value, list) and any(isinstance(v, bool) for v in value)):
            raise TypeError
        array = np.asarray(value, dtype=float)
        if shape is not None:
            array = array.reshape(shape)
    except (TypeError, ValueError):
        raise InputError(f"truth file {path}: {where} must be {_shape_text(shape)}, got {_short(value)}") from None
    if not np.isfinite(array).all():
        raise InputError(f"truth file {path}: {where} must be finite, got {_short(value)}")
    if positive and not (array > 0).all():
        raise InputError(f"truth file {path}: {where} must be positive, got {_short(value)}")
    if integer and not (array == np.round(array)).all():
        raise InputError(f"truth file {path}: {where} must be an integer, got {_short(value)}")
    return array


def _shape_text(shape: tuple[int, ...] | None) -> str:
    if shape is None or shape == ():
        return "a number"
    return "a list of points [x, y]" if shape == (-1, 2) else f"numbers of shape {shape}"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def read_truth(path: str | os.PathLike[str]) -> DiveTruth:
    """Read a truth file written by :func:`write_truth`.

    Every number is checked (finite; camera sizes, focal lengths and the frame rate positive), so a damaged or
    hand-edited truth (a ``NaN`` in ``H``) is refused with one line naming the field rather than scored.

    Raises
    ------
    InputError
        If the file is missing, not JSON (or nested too deeply to read), not a pgv truth file, or lacks a field, or
        a field has the wrong type or a value that is not finite.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"truth file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read truth file {path}: {exc}") from None
    except RecursionError:
        raise InputError(f"cannot read truth file {path}: JSON nested too deeply") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f'{path} is not a pgv truth file (no "format": "{FORMAT}")')
    if doc.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{path} has truth format version {doc.get('format_version')!r}; pgv reads {FORMAT_VERSION}")
    where = ""
    try:
        where = "camera"
        c = doc["camera"]
        size = [int(_finite(path, f"camera.{k}", c[k], (), positive=True, integer=True)) for k in ("width", "height")]
        focal = [float(_finite(path, f"camera.{k}", c[k], (), positive=True)) for k in ("fx", "fy", "hfov_deg")]
        centre = [float(_finite(path, f"camera.{k}", c[k], ())) for k in ("cx", "cy")]
        camera = Camera(size[0], size[1], focal[0], focal[1], centre[0], centre[1])
        where = "frames"
        frames = doc["frames"]
        if not isinstance(frames, list) or not all(isinstance(f, dict) for f in frames):
            raise InputError(f"truth file {path}: frames must be a list of objects")

        def column(name: str, shape: tuple[int, ...], **kw: bool) -> list[NDArray[np.float64]]:
            nonlocal where
            out = []
            for i, f in enumerate(frames):
                where = f"frames[{i}]"
                out.append(_finite(path, f"frames[{i}].{name}", f[name], shape, **kw))
            return out

        numbers = column("frame", (), integer=True)
        for i, number in enumerate(numbers):  # one entry per encoded frame, in order: the labels index by it
            if number != i:
                raise InputError(f"truth file {path}: frames[{i}].frame is {int(number)}, expected {i} (one entry per "
                                 "frame of the video, in order)")
        times = np.array(column("time_s", ()), dtype=float).reshape(-1)
        if len(times) > 1 and not (np.diff(times) > 0).all():
            i = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
            raise InputError(f"truth file {path}: frames[{i}].time_s {times[i]:g} is not after the previous frame's")
        polygons = column("target_polygon_px", (-1, 2))
        lo, hi = -0.5 - _POLYGON_TOLERANCE_PX, np.array(size) - 0.5 + _POLYGON_TOLERANCE_PX
        for i, polygon in enumerate(polygons):  # clipped to the image when written (pgv.synthetic.geometry)
            outside = ((polygon < lo) | (polygon > hi)).any(axis=1)
            if outside.any():
                x, y = polygon[np.flatnonzero(outside)[0]]
                raise InputError(f"truth file {path}: frames[{i}].target_polygon_px has the vertex ({x:.6g}, {y:.6g}) "
                                 f"outside the {size[0]}x{size[1]} image it is clipped to")
        where = "plane"
        plane = _finite(path, "plane.target_polygon_m", doc["plane"]["target_polygon_m"], (-1, 2))
        where = "fps"
        fps = float(_finite(path, "fps", doc["fps"], (), positive=True))
        where = "seed"
        seed = int(_finite(path, "seed", doc["seed"], (), integer=True))
        where = "parameters"
        if not isinstance(doc["parameters"], dict):
            raise InputError(f"truth file {path}: parameters must be an object")
        return DiveTruth(
            camera=camera,
            hfov_deg=focal[2],
            fps=fps,
            seed=seed,
            video=str(doc["video"]),
            frame=np.array(numbers, dtype=np.int64).reshape(-1),
            time_s=times,
            position_m=np.array(column("position_m", (3,)), dtype=float).reshape(-1, 3),
            yaw_deg=np.array(column("yaw_deg", ()), dtype=float).reshape(-1),
            pitch_deg=np.array(column("pitch_deg", ()), dtype=float).reshape(-1),
            roll_deg=np.array(column("roll_deg", ()), dtype=float).reshape(-1),
            H=np.array(column("H", (3, 3)), dtype=float).reshape(-1, 3, 3),
            depth_at_centre_m=np.array(column("depth_at_centre_m", ()), dtype=float).reshape(-1),
            target_polygon_px=tuple(polygons),
            target_polygon_m=plane,
            parameters=dict(doc["parameters"]),
        )
    except KeyError as exc:
        raise InputError(f"truth file {path}: {where} has no field {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"truth file {path}: {where} is malformed ({exc})") from None


def record_dive(
    simulator: DiveSimulator,
    video: str | os.PathLike[str],
    *,
    frames: Iterable[SimulatedFrame] | None = None,
    parameters: dict[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
) -> DiveTruth:
    """Render a simulated dive into ``video`` (mp4) and its truth into :func:`truth_path_for` ``(video)``.

    The video is complete under its name, and decodes into every frame written, before the truth file is written, so
    a truth file always has its whole video.

    Parameters
    ----------
    simulator : DiveSimulator
    video : str or os.PathLike
        Output video path (its folder is created if needed).
    frames : iterable of SimulatedFrame, optional
        The frames to record, in order, each with the truth of the pose it was rendered from; default
        ``simulator.frames()``, the open-loop dive. A closed-loop flight
        (:func:`pgv.synthetic.closed_loop.fly_closed_loop`) passes its frames here.
    parameters : dict, optional
        Stored as the truth's ``parameters``; default ``simulator.params.to_dict()``.
    progress : callable, optional
        Called with the number of frames done after each frame.

    Raises
    ------
    InputError
        If an output file cannot be written.
    """
    video = Path(video)
    try:
        video.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder of {video}: {exc.strerror or exc}") from exc
    params, cam = simulator.params, simulator.camera
    truths: list[FrameTruth] = []
    with VideoWriter(video, params.fps, cam.width, cam.height) as writer:
        for done, rendered in enumerate(simulator.frames() if frames is None else frames, start=1):
            writer.write(rendered.image)
            truths.append(rendered.truth)
            if progress is not None:
                progress(done)
    try:  # the encoder does not report its write errors (a full disk): a video without its truth, or none
        verify_video(video, writer.frames_written, width=cam.width, height=cam.height)
    except InputError:
        video.unlink(missing_ok=True)
        raise
    truth = DiveTruth.from_frames(
        truths,
        camera=cam,
        fps=params.fps,
        seed=params.seed,
        video=video.name,
        target_polygon_m=simulator.scene.target_polygon_m,
        parameters=params.to_dict() if parameters is None else parameters,
    )
    write_truth(truth_path_for(video), truth)
    return truth
