"""YUV 4:2:0 frames (pgv.perceptibility.planes) and what the analysis makes of them: closed forms, OpenCV's own
conversion as the reference, and the small images against those made from the full BGR frame."""

import cv2
import numpy as np
import pytest

from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.planes import YuvFrame, luma_to_gray, yuv_from_bgr, yuv_to_bgr
from pgv.perceptibility.superpixels import mask_image
from pgv.perceptibility.tracking import FoaTracker


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A smooth random colour image: colour changes over several pixels, as in video (chroma is subsampled)."""
    rng = np.random.default_rng(seed)
    coarse = rng.integers(40, 216, (h // 16 + 2, w // 16 + 2, 3), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR), (0, 0), 3.0)


@pytest.mark.parametrize(
    ("yuv", "bgr"),
    [
        ((16, 128, 128), (0, 0, 0)),  # limited-range black and white
        ((235, 128, 128), (255, 255, 255)),
        ((126, 128, 128), (128, 128, 128)),  # (126 - 16) * 255 / 219 = 128.08
        ((81, 90, 240), (0, 0, 255)),  # BT.601 limited-range red: Y 81.5, Cb 90.3, Cr 240
        ((145, 54, 34), (0, 255, 0)),  # green: Y 144.5, Cb 53.8, Cr 34.2
        ((41, 240, 110), (255, 0, 0)),  # blue: Y 41.1, Cb 240, Cr 109.8
    ],
)
def test_known_colours_limited_range(yuv, bgr):
    y, u, v = (np.full((1, 1), c, np.uint8) for c in yuv)
    np.testing.assert_allclose(yuv_to_bgr(y, u, v)[0, 0].astype(int), bgr, atol=3)


def test_full_range_is_the_jpeg_matrix():
    """Full range: R = Y + 1.402 (V - 128), G = Y - 0.344136 (U - 128) - 0.714136 (V - 128), B = Y + 1.772 (U - 128)."""
    rng = np.random.default_rng(1)
    y, u, v = (rng.integers(0, 256, (5, 7), dtype=np.uint8) for _ in range(3))
    yf, uf, vf = (c.astype(float) for c in (y, u, v))
    expected = np.stack([yf + 1.772 * (uf - 128), yf - 0.344136 * (uf - 128) - 0.714136 * (vf - 128),
                         yf + 1.402 * (vf - 128)], axis=-1)
    got = yuv_to_bgr(y, u, v, full_range=True)
    np.testing.assert_allclose(got, np.clip(np.round(expected), 0, 255), atol=1)


def test_whole_frame_matches_opencvs_i420_conversion():
    bgr = _texture(48, 64)
    frame = yuv_from_bgr(bgr)
    i420 = np.concatenate([frame.y.ravel(), frame.u.ravel(), frame.v.ravel()]).reshape(72, 64)
    reference = cv2.cvtColor(i420, cv2.COLOR_YUV2BGR_I420)
    # Same planes, same matrix: equal up to OpenCV's fixed-point rounding; the chroma upsampling differs
    # (OpenCV replicates each chroma sample, to_bgr of odd sizes interpolates), so compare the even-size path.
    np.testing.assert_array_equal(frame.to_bgr(), reference)
    mine = yuv_to_bgr(frame.y, *(cv2.resize(c, (64, 48), interpolation=cv2.INTER_NEAREST) for c in (frame.u, frame.v)))
    assert np.abs(mine.astype(int) - reference).max() <= 2


def test_round_trip_through_the_planes_is_close():
    bgr = _texture(60, 90, seed=2)
    back = yuv_from_bgr(bgr).to_bgr()
    difference = np.abs(back.astype(int) - bgr)
    assert np.median(difference) <= 2 and np.percentile(difference, 99) <= 12  # chroma is a 2 x 2 average


@pytest.mark.parametrize("shape", [(7, 9), (1, 1), (2, 3), (31, 30)])
def test_odd_sizes(shape):
    bgr = _texture(*shape, seed=3) if min(shape) >= 2 else np.full((*shape, 3), 200, np.uint8)
    frame = yuv_from_bgr(bgr)
    assert frame.shape == shape and frame.u.shape == ((shape[0] + 1) // 2, (shape[1] + 1) // 2)
    assert frame.to_bgr().shape == (*shape, 3)


def test_luma_maps_to_opencvs_grey_level():
    """BGR2GRAY of the BT.601 colour is (Y - 16) * 255 / 219: the luma weights are the matrix's."""
    rng = np.random.default_rng(4)
    y = rng.integers(16, 236, (20, 20), dtype=np.uint8)
    u, v = (rng.integers(100, 156, (20, 20), dtype=np.uint8) for _ in range(2))
    bgr = yuv_to_bgr(y, u, v)
    inside = np.all((bgr > 0) & (bgr < 255), axis=-1)  # where no channel was clipped
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    assert inside.mean() > 0.5
    assert np.abs(luma_to_gray(y).astype(int) - grey)[inside].max() <= 1
    np.testing.assert_array_equal(luma_to_gray(y, full_range=True), y)
    assert luma_to_gray(np.array([[0, 16, 235, 255]], np.uint8)).tolist() == [[0, 0, 255, 255]]


def test_bad_planes_are_refused():
    y = np.zeros((4, 6), np.uint8)
    with pytest.raises(ValueError, match="4:2:0"):
        YuvFrame(y, np.zeros((2, 2), np.uint8), np.zeros((2, 3), np.uint8))
    with pytest.raises(ValueError, match="4:2:0"):
        YuvFrame(y.astype(np.float32), np.zeros((2, 3), np.uint8), np.zeros((2, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8 array"):
        yuv_from_bgr(np.zeros((4, 4), np.uint8))


@pytest.mark.parametrize("roi", [None, (100, 50, 300, 190), (101, 51, 299, 189)])
def test_mask_image_from_planes_matches_the_bgr_path(roi):
    """Crop and downsample each plane, convert the small image: about one grey level from converting first."""
    bgr = _texture(240, 400, seed=5)
    frame = yuv_from_bgr(bgr)
    params = AnalysisParams()
    from_planes = mask_image(frame, roi, attention_params=params.attention, superpixel_params=params.superpixels)
    from_bgr = mask_image(frame.to_bgr(), roi, attention_params=params.attention,
                          superpixel_params=params.superpixels)
    assert (from_planes.roi, from_planes.step, from_planes.bgr.shape) == (from_bgr.roi, from_bgr.step,
                                                                          from_bgr.bgr.shape)
    difference = np.abs(from_planes.bgr.astype(int) - from_bgr.bgr)
    # An odd ROI edge falls inside a chroma sample: the chroma crop is rounded outwards, by half a chroma sample.
    odd = roi is not None and any(c % 2 for c in roi)
    assert np.mean(difference) < (2.0 if odd else 1.0)
    assert np.percentile(difference, 99) <= 8  # chroma edges: replicated (OpenCV) or interpolated (here)


def test_tracker_image_from_the_luma_plane():
    bgr = _texture(720, 1280, seed=6)
    frame = yuv_from_bgr(bgr)
    tracker = FoaTracker(AnalysisParams().tracking)
    reference = tracker.lk_image(cv2.cvtColor(frame.to_bgr(), cv2.COLOR_BGR2GRAY))
    luma = tracker.lk_image(frame.y)
    assert luma.scale == reference.scale
    difference = np.abs(luma_to_gray(luma.image).astype(int) - reference.image)
    assert difference.mean() < 0.6 and difference.max() <= 3  # rounding before or after two halvings
