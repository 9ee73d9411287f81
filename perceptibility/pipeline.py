"""The per-frame analysis (design §1): mask → attention → tracking → classification → replacement → servo.

:class:`Analyzer` is a plain stateful object: feed it frames in order with :meth:`Analyzer.process` and it
returns one :class:`FrameResult` per frame, a small dataclass of parallel arrays. It does no file or video
I/O; :mod:`pgv.run` streams its results into the run folder.

Order of operations within frame ``t``:

1. the mask box of frame ``t`` (:class:`pgv.perceptibility.mask.MaskSchedule`), the mask sub-image downsampled to the
   processing size and the grayscale frame halved to the tracker's size: :meth:`Analyzer.prepare`, the only work
   on the full-resolution frame. It depends on nothing but the frame and its position, so a caller may run it
   ahead, where it decodes (:mod:`pgv.video.forked`, :mod:`pgv.video.prefetch`), and hand the result to
   :meth:`Analyzer.process`;
2. saliency and superpixel candidates in the mask (:mod:`pgv.perceptibility.superpixels`, design §4): also a function of
   the frame alone, which the caller may run ahead as well (:meth:`Analyzer.attend`);
3. the tracker matches the FOAs of frame ``t − 1`` (including the replacements made there) to the
   candidates (design §5); lost FOAs drop out;
4. the convex hull of the matched FOAs is classified (Section IV-A) and the removal policy decides which of the
   flagged vertices are removed now (:mod:`pgv.perceptibility.policy`: the paper's every-frame removal,
   persistence, or anticipation of the exit); the frame's rows report these FOAs, with their vertex and removed
   flags;
5. the servo error is the hull centre of the FOAs that were kept (not removed) minus the principal point (or, with
   ``params.servo.aim == "salient"``, the centroid of the frame's salient superpixels,
   :func:`pgv.perceptibility.servo.salient_centre`, the closed loop's default); the PD law turns it into a
   yaw-rate (and pitch-rate) command (design §7);
6. removed and lost FOAs are replaced by candidates nearest the most relevant point (design §5.3); the
   replacements are reported from frame ``t + 1`` on, flagged ``is_new`` there.

With ``params.mask.centre == "hull"`` the mask box of frame ``t`` is centred on the hull centre of step 5 at frame
``t − 1``: step 1 then depends on the analysis of the previous frame and cannot run ahead
(:attr:`Analyzer.prepares_ahead` is False; :mod:`pgv.run` then decodes and prepares each frame in turn).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.classify import Classification, classify_vertices
from pgv.perceptibility.hull import hull_centre
from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.planes import YuvFrame, luma_to_gray
from pgv.perceptibility.policy import RemovalPolicy, rule_margins
from pgv.perceptibility.servo import PitchServo, YawServo, matched_motion_rate, salient_centre, servo_error
from pgv.perceptibility.superpixels import Candidates, MaskImage, candidates_from, mask_attention, mask_image
from pgv.perceptibility.tracking import FoaTracker, LkImage

__all__ = ["Analyzer", "FrameResult", "PreparedFrame"]


@dataclass(frozen=True)
class FrameResult:
    """Everything pgv reports for one analyzed frame; arrays are parallel over the frame's FOAs.

    Attributes
    ----------
    frame : int
        Frame index in the video (0-based).
    time_s : float
        Presentation time, seconds.
    segment : int
        1-based segment number.
    mask_scale : float
        Mask side as a fraction of the image side.
    mask_box : tuple of int
        ``(x0, y0, x1, y1)`` pixels, x1/y1 exclusive.
    ids : (n,) ndarray, int64
        FOA ids.
    xy : (n, 2) ndarray, float, pixels (x, y), origin top-left.
    saliency : (n,) ndarray, float, in [0, 1].
    perceptibility : (n,) ndarray, float
        Individual perceptibility of each FOA (px^m).
    perceptibility_without : (n,) ndarray, float
        Overall perceptibility without the FOA, for hull vertices; NaN for the others.
    is_vertex, removed, is_new : (n,) ndarray, bool
    overall : float
        Overall perceptibility of the n FOAs.
    threshold : float
        Section IV-A step 3 threshold; NaN when the frame was not classified.
    status : str
        ``"ok"`` or why the frame was not classified (see :mod:`pgv.perceptibility.classify`).
    classified : bool
        Whether the vertices were classified (``"tied"`` frames were, with nothing removed).
    hull_centre : (2,) ndarray, float, pixels
        Centre used for the servo error: the kept FOAs' hull centre (NaN when there is no FOA), or with the servo's
        ``aim == "salient"`` the salient centroid (the hull centre when the frame has no salient superpixel).
    error_px : (2,) ndarray, float, pixels
        ``hull_centre − (cx, cy)``.
    error_deg : (2,) ndarray, float, degrees
    yaw_rate, pitch_rate : float
        PD commands, rad/s (sign convention in :mod:`pgv.perceptibility.servo`).
    n_lost, n_candidates : int
    most_relevant : (2,) ndarray, float, pixels
        The top-saliency candidate (NaN when there is none).
    """

    frame: int
    time_s: float
    segment: int
    mask_scale: float
    mask_box: tuple[int, int, int, int]
    ids: NDArray[np.int64]
    xy: NDArray[np.float64]
    saliency: NDArray[np.float64]
    perceptibility: NDArray[np.float64]
    perceptibility_without: NDArray[np.float64]
    is_vertex: NDArray[np.bool_]
    removed: NDArray[np.bool_]
    is_new: NDArray[np.bool_]
    overall: float
    threshold: float
    status: str
    classified: bool
    hull_centre: NDArray[np.float64]
    error_px: NDArray[np.float64]
    error_deg: NDArray[np.float64]
    yaw_rate: float
    pitch_rate: float
    n_lost: int
    n_candidates: int
    most_relevant: NDArray[np.float64]

    @property
    def n_foas(self) -> int:
        """Number of FOAs reported at this frame."""
        return int(self.ids.size)

    @property
    def n_new(self) -> int:
        """Number of FOAs created for this frame."""
        return int(self.is_new.sum())


@dataclass(frozen=True, eq=False)
class PreparedFrame:
    """The full-resolution work on one frame (:meth:`Analyzer.prepare`); the rest of the analysis uses only this.

    Attributes
    ----------
    position : int
        Position of the frame among the analyzed frames.
    mask : MaskImage
        The mask sub-image at processing resolution (:func:`pgv.perceptibility.superpixels.mask_image`).
    lk_image : LkImage
        The grayscale frame at the tracker's resolution (:meth:`pgv.perceptibility.tracking.FoaTracker.lk_image`).
    candidates : Candidates or None
        The frame's candidate points (attention and superpixels, :meth:`Analyzer.attend`) if they were computed
        ahead too; None leaves them to :meth:`Analyzer.process`.
    """

    position: int
    mask: MaskImage
    lk_image: LkImage
    candidates: Candidates | None = None


_STAGES = ("prepare", "attention", "superpixels", "tracking", "classification", "servo")


class Analyzer:
    """Run the paper's method frame by frame.

    Parameters
    ----------
    camera : Camera
        Intrinsics of the video's frames.
    params : AnalysisParams
        Every parameter of the analysis.
    schedule : MaskSchedule
        Segments and mask scales, indexed by the position of the frame among the analyzed frames.
    """

    def __init__(self, camera: Camera, params: AnalysisParams, schedule: MaskSchedule) -> None:
        self.camera = camera
        self.params = params
        self.schedule = schedule
        self.tracker = FoaTracker(params.tracking)
        self.yaw = YawServo(kp=params.servo.yaw_kp, kd=params.servo.yaw_kd)
        self.pitch = PitchServo(kp=params.servo.pitch_kp, kd=params.servo.pitch_kd)
        self.policy = RemovalPolicy(params.removal, camera.width, camera.height)
        self._mask_centre: tuple[float, float] | None = None
        self._depths = None
        self._last_time: float | None = None
        self._previous_foas: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
        self._pending_new: set[int] = set()
        self._frames_without_salient_point = 0
        self._frames_unclassified = 0
        self.timings: dict[str, float] = dict.fromkeys(_STAGES, 0.0)

    @property
    def prepares_ahead(self) -> bool:
        """Whether :meth:`prepare` and :meth:`attend` may run ahead of :meth:`process` (the mask is not following)."""
        return self.params.mask.centre == "image"

    def _depths_for(self, n: int) -> NDArray[np.float64] | None:
        if self.params.task != "full6":
            return None
        return np.full(n, float(self.params.depth_m))

    def prepare(self, frame_bgr: NDArray[np.uint8] | YuvFrame, position: int) -> PreparedFrame:
        """The full-resolution work on one frame (module docstring, step 1).

        It reads only the frame, the schedule and the parameters, never the analysis state, so one other thread
        may prepare the coming frames while :meth:`process` analyzes this one, unless the mask follows the hull
        (:attr:`prepares_ahead`): then it reads the previous frame's hull centre. Its time is counted under
        ``timings["prepare"]``.

        Parameters
        ----------
        frame_bgr : (H, W, 3) ndarray, uint8, BGR, or YuvFrame
            The frame, as a BGR image or as the decoder's YUV 4:2:0 planes (:mod:`pgv.perceptibility.planes`: then
            no full-resolution colour conversion is made; the small images differ by about one grey level).
        position : int
            0-based position of the frame among the analyzed frames (indexes the mask schedule).

        Raises
        ------
        ValueError
            If the frame is not a non-empty (H, W, 3) uint8 image or a valid :class:`YuvFrame`.
        """
        t0 = time.perf_counter()
        centre = self._mask_centre if self.params.mask.centre == "hull" else None
        box = self.schedule.box_at(position, self.camera.width, self.camera.height, centre)
        mask = mask_image(
            frame_bgr, box, attention_params=self.params.attention, superpixel_params=self.params.superpixels
        )
        if isinstance(frame_bgr, YuvFrame):  # grey levels from the luma plane, mapped after the halving
            luma = self.tracker.lk_image(frame_bgr.y)
            lk_image = LkImage(luma_to_gray(luma.image, full_range=frame_bgr.full_range), luma.scale)
        else:
            lk_image = self.tracker.lk_image(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY))
        prepared = PreparedFrame(position, mask, lk_image)
        self.timings["prepare"] += time.perf_counter() - t0
        return prepared

    def attend(self, prepared: PreparedFrame) -> PreparedFrame:
        """``prepared`` with its candidate points: attention and superpixels (module docstring, step 2).

        Like :meth:`prepare`, it reads only the frame's own data and the parameters, so the caller may run it
        ahead, in another thread or process; the result is the same wherever it runs. Its time is counted under
        ``timings["attention"]`` and ``timings["superpixels"]``.
        """
        if prepared.candidates is not None:
            return prepared
        return PreparedFrame(prepared.position, prepared.mask, prepared.lk_image, self._candidates(prepared.mask))

    def _candidates(self, mask: MaskImage) -> Candidates:
        t0 = time.perf_counter()
        attention = mask_attention(mask, attention_params=self.params.attention)
        t1 = time.perf_counter()
        candidates = candidates_from(attention, superpixel_params=self.params.superpixels)
        self.timings["attention"] += t1 - t0
        self.timings["superpixels"] += time.perf_counter() - t1
        return candidates

    def process(self, frame_bgr: NDArray[np.uint8] | None, position: int, time_s: float, *,
                source_frame: int | None = None, prepared: PreparedFrame | None = None) -> FrameResult:
        """Analyze one frame.

        Parameters
        ----------
        frame_bgr : (H, W, 3) ndarray, uint8, BGR, or None
            The frame; unused (and may be None) when ``prepared`` is given.
        position : int
            0-based position of the frame among the analyzed frames (indexes the mask schedule).
        time_s : float
            Presentation time in seconds (drives the servo's derivative).
        source_frame : int, optional
            Frame index in the video (differs from ``position`` with ``--stride``/``--start``).
        prepared : PreparedFrame, optional
            :meth:`prepare` of this frame, if the caller made it already (e.g. in a decoding thread).

        Raises
        ------
        ValueError
            If ``prepared`` is of another position, or as :meth:`prepare`.
        """
        if prepared is None:
            if frame_bgr is None:
                raise ValueError("process needs the frame or its prepared form")
            prepared = self.prepare(frame_bgr, position)
        elif prepared.position != position:
            raise ValueError(f"prepared frame is of position {prepared.position}, not {position}")
        cam = self.camera
        segment = self.schedule.segment_of(position)
        scale = self.schedule.scale_at(position)
        candidates = prepared.candidates if prepared.candidates is not None else self._candidates(prepared.mask)
        t1 = time.perf_counter()
        foas = self.tracker.update(candidates, gray=prepared.lk_image)
        t2 = time.perf_counter()

        n = foas.ids.size
        cls: Classification = classify_vertices(
            foas.xy, cam, rule=self.params.rule, task=self.params.task, depths=self._depths_for(n)
        )
        decision = self.policy.decide(foas.ids, foas.xy, cls.is_removed, rule_margins(cls, n))
        removed = decision.removed
        is_vertex = np.zeros(n, dtype=bool)
        is_vertex[cls.vertices] = True
        without = np.full(n, np.nan)
        without[cls.vertices] = cls.perceptibility_without
        t3 = time.perf_counter()

        kept = foas.xy[~removed]
        # With nothing (or everything) removed this is the hull of all the FOAs, which classification has.
        centre = hull_centre(kept) if 0 < kept.shape[0] < n else cls.centre
        if self.params.servo.aim == "salient":
            salient = salient_centre(candidates.xy, candidates.saliency, candidates.area,
                                     self.params.servo.aim_saliency)
            if np.all(np.isfinite(salient)):
                centre = salient
        if np.all(np.isfinite(centre)):
            self._mask_centre = (float(centre[0]), float(centre[1]))
        error = servo_error(centre, cam)
        error_px, error_rad = np.asarray(error.px, dtype=float), np.asarray(error.rad, dtype=float)
        dt = None if self._last_time is None else time_s - self._last_time
        if np.all(np.isfinite(error_px)) and (dt is None or dt > 0):
            rate: list[float | None] = [None, None]
            if self.params.servo.derivative == "foas":
                motion = None
                if dt is not None and self._previous_foas is not None:
                    motion = matched_motion_rate(*self._previous_foas, foas.ids, foas.xy, dt)
                rate = [0.0, 0.0] if motion is None else [float(motion[0]), float(motion[1])]
            yaw_rate = self.yaw.step(float(error_px[0]), dt if dt is not None else 1.0, rate[0])
            pitch_rate = self.pitch.step(float(error_px[1]), dt if dt is not None else 1.0, rate[1])
        else:
            yaw_rate = pitch_rate = 0.0
        self._last_time = time_s
        if self.params.servo.derivative == "foas":  # the positions the next frame's error rate is measured from
            self._previous_foas = (foas.ids.copy(), foas.xy.copy())
        t4 = time.perf_counter()

        is_new = foas.is_new | np.array([i in self._pending_new for i in foas.ids.tolist()], bool)
        replaced = self.tracker.replace(foas.ids[removed], candidates)
        self._pending_new = set(replaced.new_ids.tolist())
        if not np.any(candidates.saliency > 0):  # no candidate, or a flat frame (all black, uniform grey)
            self._frames_without_salient_point += 1
        if not cls.classified:
            self._frames_unclassified += 1
        t5 = time.perf_counter()

        self.timings["tracking"] += (t2 - t1) + (t5 - t4)
        self.timings["classification"] += t3 - t2
        self.timings["servo"] += t4 - t3
        most = candidates.xy[0] if candidates.xy.shape[0] else np.full(2, np.nan)
        return FrameResult(
            frame=position if source_frame is None else source_frame,
            time_s=time_s,
            segment=segment.index,
            mask_scale=scale,
            mask_box=prepared.mask.roi,
            ids=foas.ids,
            xy=foas.xy,
            saliency=foas.saliency,
            perceptibility=cls.individual,
            perceptibility_without=without,
            is_vertex=is_vertex,
            removed=removed,
            is_new=is_new,
            overall=cls.overall,
            threshold=cls.threshold,
            status=cls.status,
            classified=bool(cls.classified),
            hull_centre=centre,
            error_px=error_px,
            error_deg=np.degrees(error_rad),
            yaw_rate=float(yaw_rate),
            pitch_rate=float(pitch_rate),
            n_lost=int(foas.lost_ids.size),
            n_candidates=int(candidates.xy.shape[0]),
            most_relevant=np.asarray(most, dtype=float),
        )

    def warnings(self) -> list[str]:
        """Conditions worth a line in the manifest (valid but poor input)."""
        out = []
        if self._frames_without_salient_point:
            out.append(f"{self._frames_without_salient_point} frame(s) had no salient candidate point")
        if self._frames_unclassified:
            out.append(f"{self._frames_unclassified} frame(s) could not be classified (see the status column)")
        return out
