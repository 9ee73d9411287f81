"""Reproduction of the paper's Fig. 2: overall ω of five coplanar points against distance and camera orientation.

The paper (Section III) views "a paper sheet with colored circles", five of them the image features, from known
distances and orientations, and reports that "ω increases when the camera is centering the target". The exact
setup is not published; here it is:

* **Target**: five points on the reef plane ``Z = 0`` in a dice-five pattern, the centre and the corners of a
  20 cm square (:data:`PATTERN_M`).
* **Camera**: pgv's default intrinsics, 640 × 480 px with a 90° horizontal field of view (``f = 320 px``).
* **Setup "arc"** (the paper's semicircle): the camera on a circle of radius ``d`` about the target centre in the
  horizontal plane, always looking at the centre; the angle is between the optical axis and the sheet's normal.
  The target stays centred and is seen more and more obliquely.
* **Setup "turn"**: the camera at distance ``d`` on the sheet's normal, turned (yaw) by the angle; at 0° it
  centres the target, otherwise the target moves off-centre towards the image edge.
* Distances :data:`DISTANCES_M` (0.3–2 m), angles :data:`ANGLES_DEG` (−40…40°); pose conventions of
  :mod:`pgv.synthetic.geometry`.
* **ω**: overall perceptibility of the five points (design §3) under ``full6`` (Eq. 2, each point's depth from the
  geometry) and ``rot2`` (Eq. 3, no depth). A configuration in which a point leaves the image is not drawn.

:func:`fig2_perceptibility` computes the grid, :func:`fig2_figure` draws it, :func:`plot_fig2` writes the PNG
(``docs/make_fig2.py`` makes ``docs/fig2_perceptibility_vs_pose.png``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from pgv.atomic import atomic_path
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.measure import overall_perceptibility
from pgv.synthetic import CameraPose, depth_at_pixels, plane_to_image_homography, project_plane_points

__all__ = [
    "ANGLES_DEG",
    "CAMERA",
    "DISTANCES_M",
    "PATTERN_M",
    "SETUPS",
    "fig2_figure",
    "fig2_perceptibility",
    "fig2_pose",
    "plot_fig2",
]

#: The five coplanar points, plane metres (X, Y): the centre and the corners of a 20 cm square.
PATTERN_M = np.array([[0.0, 0.0], [-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
#: Camera-target distances, metres.
DISTANCES_M = (0.3, 0.5, 0.75, 1.0, 1.5, 2.0)
#: Camera orientations, degrees.
ANGLES_DEG = tuple(float(a) for a in np.arange(-40, 41, 2))
#: pgv's default camera (design §2): 640 x 480 px, 90° horizontal field of view.
CAMERA = Camera.from_hfov(640, 480)
#: The two ways of varying the orientation (module docstring).
SETUPS = ("arc", "turn")
_TASKS = ("full6", "rot2")
_TITLES = {
    "arc": "(a) on a semicircle, looking at the target: angle = obliquity, target centred",
    "turn": "(b) on the target's normal, turned by the angle: target off-centre",
}


def fig2_pose(setup: str, distance_m: float, angle_deg: float) -> CameraPose:
    """Camera pose of one configuration (module docstring).

    Parameters
    ----------
    setup : {"arc", "turn"}
    distance_m : float
        Distance from the camera to the target centre, metres.
    angle_deg : float
        Orientation, degrees; positive puts the camera to the right of the target ("arc") or turns it right
        ("turn").

    Raises
    ------
    ValueError
        For an unknown setup.
    """
    if setup == "arc":
        a = math.radians(angle_deg)
        # Camera at (d sin a, 0, -d cos a); yaw -a turns the optical axis back onto the target centre.
        return CameraPose((distance_m * math.sin(a), 0.0, -distance_m * math.cos(a)), yaw_deg=-angle_deg)
    if setup == "turn":
        return CameraPose((0.0, 0.0, -distance_m), yaw_deg=angle_deg)
    raise ValueError(f"setup must be one of {SETUPS}, got {setup!r}")


def fig2_perceptibility(
    setup: str,
    task: str,
    *,
    distances_m: tuple[float, ...] = DISTANCES_M,
    angles_deg: tuple[float, ...] = ANGLES_DEG,
    camera: Camera = CAMERA,
) -> NDArray[np.float64]:
    """Overall perceptibility of :data:`PATTERN_M` over the grid of distances and orientations.

    Parameters
    ----------
    setup : {"arc", "turn"}
    task : {"full6", "rot2"}
        ``full6`` takes each point's depth from the geometry.
    distances_m, angles_deg : tuple of float
        The grid, metres and degrees.
    camera : Camera

    Returns
    -------
    (D, A) ndarray, float
        ω in px^m units of the task (``rot2``: px²); NaN where a point is outside the image.
    """
    omega = np.full((len(distances_m), len(angles_deg)), np.nan)
    for i, d in enumerate(distances_m):
        for j, a in enumerate(angles_deg):
            H = plane_to_image_homography(camera, fig2_pose(setup, d, a))
            xy = project_plane_points(H, PATTERN_M)
            if camera.contains(np.nan_to_num(xy, nan=-1.0)).all():
                depths = depth_at_pixels(H, xy) if task == "full6" else None
                omega[i, j] = overall_perceptibility(xy, camera, task, depths)
    return omega


def fig2_figure(camera: Camera = CAMERA) -> Figure:
    """The reproduction of Fig. 2: rows the two setups, columns ``full6`` (log scale) and ``rot2`` (ω / f²)."""
    fig = Figure(figsize=(11, 8), dpi=150, layout="constrained")
    fig.suptitle(
        "Fig. 2 reproduction: overall motion perceptibility of five coplanar points (20 cm square + centre)\n"
        f"against camera distance and orientation; camera {camera.width}×{camera.height} px, "
        f"{camera.hfov_deg:.0f}° field of view, f = {camera.fx:.0f} px",
        fontsize=11,
    )
    axes = fig.subplots(len(SETUPS), len(_TASKS), sharex=True)
    colours = [f"C{k}" for k in range(len(DISTANCES_M))]
    for row, setup in enumerate(SETUPS):
        for col, task in enumerate(_TASKS):
            ax = axes[row, col]
            omega = fig2_perceptibility(setup, task, camera=camera)
            if task == "rot2":
                omega = omega / camera.f**2
                ax.axhline(len(PATTERN_M), color="0.6", lw=0.8, ls=":")
                ax.set_ylabel("ω / f²  (rot2, Eq. 3; 5 = all points at the centre)")
            else:
                ax.set_yscale("log")
                ax.set_ylabel("ω  (full6, Eq. 2; px³·(px/m)³)")
            for k, d in enumerate(DISTANCES_M):
                ax.plot(ANGLES_DEG, omega[k], color=colours[k], marker="o", ms=2.5, lw=1.2, label=f"{d:g} m")
            ax.axvline(0.0, color="0.6", lw=0.8, ls="--")
            ax.set_title(f"{task} — {_TITLES[setup]}", fontsize=8.5)
            ax.grid(True, which="major", alpha=0.3)
            if row == len(SETUPS) - 1:
                ax.set_xlabel("camera orientation (degrees)")
    axes[0, 0].legend(title="distance", fontsize=8, title_fontsize=8, ncol=2)
    axes[1, 1].text(
        0.02, 0.97, "gaps: a point leaves the field of view", transform=axes[1, 1].transAxes, va="top", fontsize=8
    )
    return fig


def plot_fig2(out_path: str | os.PathLike[str]) -> Path:
    """Draw :func:`fig2_figure` and write it as PNG to ``out_path`` atomically; returns the path."""
    path = Path(out_path)
    with atomic_path(path, suffix=".png") as tmp:
        fig2_figure().savefig(tmp, format="png")
    return path
