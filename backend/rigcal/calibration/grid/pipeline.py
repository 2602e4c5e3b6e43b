"""Grid calibration end to end: features once per frame, pair registration, sub-pixel correspondences,
ruler lines, and the full-model fit. Pure: arrays in, frozen dataclasses out."""

import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from rigcal.calibration.errors import CalibrationDataError
from rigcal.calibration.grid.frame_source import FrameSource, NormalisedFrames, sample_frames
from rigcal.calibration.grid.full_fit import FitData
from rigcal.calibration.grid.full_model import FullModel, fit_rig_model
from rigcal.calibration.grid.overlaps import (
    flat_field_from_samples,
    gain_from_samples,
    plan_pairs,
    track_correspondences,
    uniform_flat_from_samples,
)
from rigcal.calibration.grid.registration import PairShift, register_guided
from rigcal.calibration.grid.ruler_lines import frame_line_points, ruler_families
from rigcal.calibration.grid.seeding import find_coarse_map, guided_gate_px, pairs_text, seed_factor
from rigcal.calibration.grid.sift import FrameFeatures, detect_features
from rigcal.calibration.grid.threads import map_ordered, worker_count
from rigcal.calibration.grid.track_noise import predict_correspondence_sigma_px

MIN_TRACKS = 5           # sub-pixel tracks a pair needs to count as registered (a ruler strip has few corners)
MIN_OVERLAP = 0.03       # planned pairs: predicted overlap at least this share of the frame
SAMPLE_STEP_PX = 4       # the flat field and the gain are estimated from every 4th pixel of every frame
NORM_CACHE_BYTES = 64 << 20  # normalised frames kept for reuse (pairs share frames); docs/limits.md


@dataclass(frozen=True)
class PairResult:
    """One overlapping pair: its registration and the sub-pixel tracks (correspondences) the fit uses."""

    i: int
    j: int
    registration: PairShift
    tracks_i_px: np.ndarray
    tracks_j_px: np.ndarray


@dataclass(frozen=True)
class GridCalibration:
    """What a grid calibration produces: the pairs, the full model, the coarse camera map and timings.

    `features` holds SIFT features per frame when a ruler is in view (the paper model uses them), else ().
    `registration` summarises the seeds, the coarse map and every planned pair that was rejected, and why.
    """

    pairs: tuple[PairResult, ...]
    features: tuple[FrameFeatures, ...]
    full: FullModel
    J0_px_per_um: np.ndarray
    timings_s: dict = field(default_factory=dict)
    registration: dict = field(default_factory=dict)


def detect_frame_features(*, image: np.ndarray, max_features: int, downscale: int = 2) -> FrameFeatures:
    """Detect SIFT once per frame on a downscaled copy (the fit refines to sub-pixel; SIFT only seeds it)."""
    if downscale == 1:
        return detect_features(image=image, max_features=max_features)
    small = cv2.resize(image, None, fx=1.0 / downscale, fy=1.0 / downscale, interpolation=cv2.INTER_AREA)
    f = detect_features(image=small, max_features=max_features)
    # pixel centres: full-resolution u = downscale·u_small + (downscale − 1)/2
    kp = (f.keypoints_px * downscale + (downscale - 1) / 2.0).astype(f.keypoints_px.dtype)
    return FrameFeatures(kp, f.descriptors, f.sizes_px * downscale, image.shape[1], image.shape[0])


def _register_and_track(norm, i: int, j: int, prior: np.ndarray, gate_px: float) -> PairResult | PairShift:
    image_a, image_b = norm[i], norm[j]
    reg, shift = register_guided(image_a=image_a, image_b=image_b, prior_px=prior, gate_px=gate_px)
    if shift is None:
        return reg
    pa, pb = track_correspondences(image_a=image_a, image_b=image_b, shift_px=np.array(shift))
    if len(pa) < MIN_TRACKS:
        return replace(reg, ok=False, reason=f"only {len(pa)} sub-pixel tracks survive (need {MIN_TRACKS})")
    return PairResult(i, j, replace(reg, n_matches=len(pa), n_inliers=len(pa), points_a_px=pa, points_b_px=pb), pa, pb)


def _check_registered(pairs: list[PairResult], rejected: list[tuple[int, int, str]], positions_um, names) -> None:
    """Refuse a capture whose registered pairs cannot determine the camera map (two directions)."""
    moves = np.array([positions_um[p.j] - positions_um[p.i] for p in pairs]).reshape(-1, 2)
    if len(pairs) >= 2 and np.linalg.matrix_rank(moves, tol=1e-6 * max(1.0, float(np.abs(moves).max()))) == 2:
        return
    what = "no pair registered" if not pairs else f"the {len(pairs)} registered pair(s) move along one direction only"
    raise CalibrationDataError(f"{what}, so the camera map cannot be determined; rejected: "
                               f"{pairs_text(rejected, names) if rejected else 'none'}")


def _relative_commands(positions_um: np.ndarray) -> np.ndarray:
    return np.vstack([np.zeros(2), np.diff(positions_um, axis=0)])


def calibrate_grid(*, images: FrameSource, positions_um: np.ndarray, nominal_um_per_px: float,
                   ruler_pitch_um: float | None, start_dir: tuple[int, int] = (0, 0),
                   max_features: int = 2000, max_line_points: int = 400, progress: Callable[[float, str], None] | None = None,
                   frame_names: list[str] | None = None, check_cancel: Callable[[], None] | None = None) -> GridCalibration:
    """Calibrate a capture: features, pair registration, sub-pixel tracks, ruler lines, then the full model.

    The capture is paper 000's grid (Hao et al. 2023, §5.1 and Fig. 10: 40 frames, half a frame apart); the model
    fitted is RigCal's full rig model (docs/full-model.md), not an equation of the papers. Pairs are planned
    from the positions (docs/registration.md).

    Parameters
    ----------
    images : FrameSource (a list of arrays is one) of (H, W) or (H, W, 3) ndarray
        The N frames in capture order; 8- or 16-bit, grayscale or colour (converted to grayscale). Read one
        frame at a time, each as often as a step needs it (docs/limits.md, "Calibration memory"): a source that
        decodes stored frames on demand keeps the capture out of memory.
    positions_um : (N, 2) array_like
        Commanded stage position (x, y) of each frame, µm, in the stage frame (docs/conventions.md).
    nominal_um_per_px : float
        The nominal scale, µm per px: plans the pairs and seeds the camera map.
    ruler_pitch_um : float or None
        Pitch of the ruler in view, µm; None without a ruler (the scale is then held at the nominal one).
    start_dir : (int, int), optional
        Approach direction per axis before the first frame (−1, +1; 0 = unknown).
    max_features : int, optional
        SIFT keypoints kept per frame (only with a ruler).
    max_line_points : int, optional
        Ruler-line points kept per frame.
    progress : callable(fraction, message), optional
        Called as the work goes; may raise to cancel.
    frame_names : list of str, optional
        File names of the frames, used in error messages.
    check_cancel : callable(), optional
        Called after every frame, seed, pair and ruler-line frame and before every solver iteration; whatever
        it raises stops the calibration there.

    Returns
    -------
    GridCalibration
        The registered pairs with their tracks (px), the SIFT features (with a ruler), the FullModel (every
        parameter with its standard uncertainty, units in the names), the coarse camera map J0 (px per µm),
        the timings (s) and a registration report (seeds, gate, rejected pairs and why).

    Raises
    ------
    CalibrationDataError
        No two frames overlap at the nominal scale, the coarse camera map cannot be found, or the registered
        pairs cannot determine the camera map (the message names the pairs and why).
    """
    report = progress or (lambda _p, _m: None)
    check = check_cancel or (lambda: None)
    positions_um = np.asarray(positions_um, dtype=float)
    t = {"start": time.perf_counter()}
    samples, (height, width) = sample_frames(frames=images, step_px=SAMPLE_STEP_PX, check_cancel=check)
    flat = (flat_field_from_samples(samples=samples, shape=(height, width), step_px=SAMPLE_STEP_PX) if ruler_pitch_um
            else uniform_flat_from_samples(samples=samples, shape=(height, width), step_px=SAMPLE_STEP_PX))
    gain = gain_from_samples(samples=samples, flat=flat, step_px=SAMPLE_STEP_PX)
    del samples
    norm = NormalisedFrames(frames=images, flat=flat, gain=gain, cache_bytes=NORM_CACHE_BYTES)
    n = len(norm)
    with ThreadPoolExecutor(max_workers=worker_count()) as pool:
        features = []
        if ruler_pitch_um:  # the paper model needs SIFT features, and they are the seeds' fallback on a ruler
            features = map_ordered(pool, lambda k: detect_frame_features(image=norm[k], max_features=max_features),
                                    list(range(n)), lambda k: report(0.3 * (k + 1) / n, f"features of frame {k + 1}/{n}"),
                                    check)
        t["features"] = time.perf_counter()
        coarse, seed_report = find_coarse_map(pool, norm, positions_um, nominal_um_per_px, features, frame_names, check)
        gate = guided_gate_px(coarse, seed_factor(width, height), width, height)
        planned = plan_pairs(positions_um=positions_um, J0=coarse.J0_px_per_um, width_px=width, height_px=height,
                             min_overlap=MIN_OVERLAP)
        results = map_ordered(pool, lambda p: _register_and_track(norm, p[0], p[1], p[2], gate), planned,
                               lambda n: report(0.3 + 0.4 * (n + 1) / len(planned),
                                                f"registered pair {n + 1}/{len(planned)}"), check)
        pairs = [r for r in results if isinstance(r, PairResult)]
        rejected = [(i, j, r.reason) for (i, j, _), r in zip(planned, results) if not isinstance(r, PairResult)]
        _check_registered(pairs, rejected, positions_um, frame_names)
        t["registration"] = time.perf_counter()
        line_frame, line_pts, line_fam = [], [], []
        if ruler_pitch_um:
            found = map_ordered(pool, lambda k: frame_line_points(norm[k], ruler_pitch_um / nominal_um_per_px,
                                                              max_line_points), list(range(n)),
                                 lambda k: report(0.7 + 0.1 * (k + 1) / n, f"ruler lines of frame {k + 1}/{n}"), check)
            for k, got in enumerate(found):
                if got is None:
                    continue
                pts, fam = got
                line_frame.append(np.full(len(fam), k))
                line_pts.append(pts)
                line_fam.append(ruler_families(fam, coarse.J0_px_per_um))
            report(0.8, "ruler lines extracted")
    t["lines"] = time.perf_counter()
    data = _fit_data(width, height, positions_um, start_dir, pairs, line_frame, line_pts, line_fam, ruler_pitch_um)
    sigma = predict_correspondence_sigma_px(images=norm, pairs=[(p.i, p.j, p.tracks_i_px, p.tracks_j_px)
                                                                for p in pairs], check_cancel=check)
    norm.release()  # the fit reads no frame: the cached normalised frames go before the fit's own arrays come
    data = replace(data, nominal_um_per_px=nominal_um_per_px, corr_sigma_px=sigma)
    full = fit_rig_model(data=data, J0=coarse.J0_px_per_um, check_cancel=check)
    t["fit"] = time.perf_counter()
    report(1.0, "full model fitted")
    timings = {"features_s": t["features"] - t["start"], "registration_s": t["registration"] - t["features"],
               "lines_s": t["lines"] - t["registration"], "fit_s": t["fit"] - t["lines"],
               "total_s": t["fit"] - t["start"]}
    summary = {"coarse_map": {"theta_deg": coarse.theta_deg, "flip": coarse.flip,
                              "j0_px_per_um": coarse.J0_px_per_um.ravel().tolist(),
                              "seed_residual_rms_px": coarse.residual_rms_px,
                              "seed_residual_max_px": coarse.residual_max_px,
                              "seeds_agreeing": [list(p) for p in coarse.inliers]},
               "seeds": seed_report, "gate_px": gate, "planned": len(planned), "registered": len(pairs),
               "rejected": [{"i": i, "j": j, "reason": why} for i, j, why in rejected]}
    return GridCalibration(pairs=tuple(pairs), features=tuple(features), full=full, J0_px_per_um=coarse.J0_px_per_um,
                           timings_s=timings, registration=summary)


def _fit_data(width, height, positions_um, start_dir, pairs, line_frame, line_pts, line_fam, pitch) -> FitData:
    def cat(parts, shape):
        return np.concatenate(parts) if parts else np.zeros(shape)

    return FitData(
        width_px=width, height_px=height, commands_um=_relative_commands(positions_um),
        start_dir=(int(start_dir[0]), int(start_dir[1])),
        corr_i=cat([np.full(len(p.tracks_i_px), p.i) for p in pairs], (0,)).astype(int),
        corr_j=cat([np.full(len(p.tracks_i_px), p.j) for p in pairs], (0,)).astype(int),
        pts_i_px=cat([p.tracks_i_px for p in pairs], (0, 2)), pts_j_px=cat([p.tracks_j_px for p in pairs], (0, 2)),
        line_frame=cat(line_frame, (0,)).astype(int), line_pts_px=cat(line_pts, (0, 2)),
        line_family=cat(line_fam, (0,)).astype(int), ruler_pitch_um=pitch if line_frame else None,
        ruler_stated_pitch_um=pitch)
