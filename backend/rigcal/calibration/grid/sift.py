"""SIFT features detected once per frame (paper 000 §4.1B), and the matching of two frames' descriptors.

OpenCV's SIFT doubles the image first, so detecting on a 2× reduced copy (downscale=2) costs about a quarter
and registers ruler frames as accurately; keypoints and sizes always come back in full-frame pixels. Matching
is either global (Lowe's ratio test, a frame's own look-alikes counting as rivals) or gated by a prior shift,
which stops the ruler's periodic grid from aliasing; the large, distinctive keypoints are the ruler's
non-periodic marks. `keypoint_registration` turns the matches into a pair's translation.
"""

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from rigcal.calibration.errors import CalibrationInputError

_COARSE_FEATURES = 800  # at most this many of the largest keypoints are matched globally without a prior
_COARSE_MIN = 100
_COARSE_SIZE_RATIO = 1.5
_MAX_DESCRIPTOR_DIST = 0.55


@dataclass(frozen=True)
class FrameFeatures:
    """SIFT keypoints (px, our pixel-centre convention) and their 128-float descriptors for one frame."""

    keypoints_px: np.ndarray
    descriptors: np.ndarray
    sizes_px: np.ndarray
    width_px: int
    height_px: int


def _as_gray_u8(image: np.ndarray) -> np.ndarray:
    """Return an 8-bit single-channel view of an image (16-bit and float are rescaled by their range)."""
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2 or min(img.shape) < 16:
        raise CalibrationInputError(f"image must be a 2-D grayscale array of at least 16×16 px, got shape {img.shape}",
                                    field="image")
    if img.dtype == np.uint8:
        return img
    f = img.astype(np.float32)
    lo, hi = float(np.min(f)), float(np.max(f))
    if img.dtype == np.uint16:
        lo, hi = 0.0, 65535.0
    elif not np.isfinite(lo) or not np.isfinite(hi):
        raise CalibrationInputError("image contains non-finite values", field="image")
    if hi <= lo:
        return np.zeros(img.shape, np.uint8)
    return np.clip((f - lo) * (255.0 / (hi - lo)) + 0.5, 0, 255).astype(np.uint8)


def detect_features(*, image: np.ndarray, max_features: int = 4000, mask: np.ndarray | None = None,
                    downscale: int = 1) -> FrameFeatures:
    """Detect SIFT keypoints and descriptors once for a frame (downscale > 1: on a reduced copy, full-frame px out)."""
    if int(max_features) < 1:
        raise CalibrationInputError(f"max_features must be ≥ 1, got {max_features}", field="max_features")
    if int(downscale) < 1:
        raise CalibrationInputError(f"downscale must be an integer ≥ 1, got {downscale}", field="downscale")
    gray = _as_gray_u8(image)
    height, width = gray.shape
    m = None
    if mask is not None:
        m = np.asarray(mask)
        if m.shape != gray.shape:
            raise CalibrationInputError(f"mask shape {m.shape} differs from image shape {gray.shape}", field="mask")
        m = (m != 0).astype(np.uint8) * 255
    f = int(downscale)
    if f > 1:
        gray = cv2.resize(gray, (width // f, height // f), interpolation=cv2.INTER_AREA)
        if m is not None:
            m = cv2.resize(m, (width // f, height // f), interpolation=cv2.INTER_NEAREST)
    sift = cv2.SIFT_create(nfeatures=int(max_features))  # type: ignore[attr-defined]  # in cv2, not in its stubs
    kps, desc = sift.detectAndCompute(gray, m)
    if not kps:
        return FrameFeatures(np.zeros((0, 2), np.float32), np.zeros((0, 128), np.float32),
                             np.zeros(0, np.float32), width, height)
    pts = np.array([k.pt for k in kps], np.float32)
    sizes = np.array([k.size for k in kps], np.float32) * f
    if f > 1:  # a reduced pixel centre (j', i') sits at f·j' + (f − 1)/2 in the full frame
        pts = pts * f + (f - 1) / 2.0
    return FrameFeatures(pts, np.ascontiguousarray(desc, np.float32), sizes, width, height)


def match_descriptors(*, descriptors_a: np.ndarray, descriptors_b: np.ndarray,
                      ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Return index pairs passing Lowe's ratio test, where the runner-up may also be a twin in frame a itself.

    Counting a's own near-duplicates as rivals drops the features of a periodic pattern (the ruler's grid
    crossings), which would otherwise match their look-alikes at the same pixel position in b.
    """
    da, db = descriptors_a, descriptors_b
    if len(db) < 2 or len(da) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    knn = matcher.knnMatch(da, db, k=2)
    own = matcher.knnMatch(da, da, k=2)
    twin = np.full(len(da), np.inf)
    for pair in own:
        for m in pair:
            if m.trainIdx != m.queryIdx:
                twin[m.queryIdx] = min(twin[m.queryIdx], m.distance)
    ia, ib = [], []
    for pair in knn:
        if len(pair) == 2:
            best, second = pair
            if best.distance < ratio * min(second.distance, twin[best.queryIdx]):
                ia.append(best.queryIdx)
                ib.append(best.trainIdx)
    return np.asarray(ia, np.int64), np.asarray(ib, np.int64)


def match_near_shift(*, features_a: FrameFeatures, features_b: FrameFeatures, shift_px: np.ndarray, gate_px: float,
                     ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Return index pairs whose b point lies within gate_px of a + shift_px, ratio-tested among those candidates.

    A lone candidate has no runner-up, so every match must also be closer than _MAX_DESCRIPTOR_DIST of
    the descriptors' typical norm (a genuine match sits near 0.25 of it, an unrelated one near 1).
    """
    fa, fb, prior = features_a, features_b, shift_px
    tree = cKDTree(fb.keypoints_px.astype(np.float64))
    cands = tree.query_ball_point(fa.keypoints_px.astype(np.float64) + prior, r=gate_px)
    lens = np.fromiter((len(c) for c in cands), np.int64, len(cands))
    if lens.sum() == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    qa = np.repeat(np.arange(len(cands)), lens)
    qb = np.concatenate([np.asarray(c, np.int64) for c in cands if c])
    dist = np.linalg.norm(fa.descriptors[qa] - fb.descriptors[qb], axis=1)
    order = np.lexsort((dist, qa))
    qa, qb, dist = qa[order], qb[order], dist[order]
    first = np.flatnonzero(np.r_[True, qa[1:] != qa[:-1]])
    nxt = first + 1
    has_second = (nxt < len(qa)) & (qa[np.minimum(nxt, len(qa) - 1)] == qa[first])
    second = np.where(has_second, dist[np.minimum(nxt, len(qa) - 1)], np.inf)
    norm = float(np.median(np.linalg.norm(fa.descriptors, axis=1)))
    keep = (dist[first] < ratio * second) & (dist[first] < _MAX_DESCRIPTOR_DIST * norm)
    return qa[first][keep], qb[first][keep]


def select_distinctive(*, features: FrameFeatures) -> FrameFeatures:
    """Return the coarse-stage keypoints: the largest ones, above 1.5× the median size.

    Keypoints about as small as the grid's line width describe nothing but the periodic crossings, whose
    look-alikes at the same pixel position (same distortion, same vignetting) would win a global match.
    """
    sizes = features.sizes_px
    big = np.flatnonzero(sizes > _COARSE_SIZE_RATIO * np.median(sizes)) if len(sizes) else np.zeros(0, np.int64)
    if len(big) < _COARSE_MIN:
        big = np.argsort(-sizes, kind="stable")[:_COARSE_MIN]
    if len(big) > _COARSE_FEATURES:
        big = big[np.argsort(-sizes[big], kind="stable")[:_COARSE_FEATURES]]
    return _subset(features, np.sort(big))


def _subset(features: FrameFeatures, idx: np.ndarray) -> FrameFeatures:
    """Return the features at idx."""
    return FrameFeatures(features.keypoints_px[idx], features.descriptors[idx], features.sizes_px[idx],
                         features.width_px, features.height_px)
