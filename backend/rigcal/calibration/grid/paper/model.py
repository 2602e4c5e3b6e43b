"""Paper 000's model (Hao et al. 2023): Tables 1–3 from one capture (eq. 3–13).

What the model is (the paper's errata and our reading of them: docs/paper-notes.md):
- Table 1 — k, u0, v0 from line straightness (eq. 9, `distortion`), H and its decomposition
  (eq. 5, 6, 10, `homography`) on the first frame with ruler lines.
- Tables 2–3 — θ (eq. 11), Δ per direction (eq. 12) and μ per quadrant (eq. 13) from the registered
  consecutive pairs (`pairs`; registrations use undistorted keypoints, eq. 3 first).
The compensation that uses the model (eq. 14–17) is `compensation`.
"""

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from rigcal.calibration.errors import CalibrationDataError, CalibrationInputError
from rigcal.calibration.grid.homography import decompose_homography, fit_ruler_homography
from rigcal.calibration.grid.paper.distortion import fit_paper_distortion, undistort_points
from rigcal.calibration.grid.paper.pairs import PairResult, measure_pair_terms, register_consecutive_pairs
from rigcal.calibration.jsonable import to_jsonable
from rigcal.calibration.lines import extract_line_points


@dataclass(frozen=True)
class PaperModel:
    """Every coefficient of paper 000's Tables 1–3 (our conventions; units in the names) and μ per quadrant."""

    fx_px_per_um: float
    fy_px_per_um: float
    u0_px: float
    v0_px: float
    u0_corner_px: float
    v0_corner_px: float
    k_per_px2: float
    k1_half_diagonal: float
    magnification: float | None
    magnification_ratio: float | None
    rotation: tuple[tuple[float, ...], ...]
    translation_um: tuple[float, float, float]
    delta_x_um: float
    delta_y_um: float
    ruler_rotation_deg: float
    homography: tuple[tuple[float, ...], ...]
    distortion_rms_px: float
    theta_deg: float
    theta_std_deg: float
    theta_y_deg: float
    flip: bool
    delta_xp_px: float
    delta_xm_px: float
    delta_yp_px: float
    delta_ym_px: float
    delta_xp_rel: float
    delta_xm_rel: float
    delta_yp_rel: float
    delta_ym_rel: float
    mu_quadrants: tuple[tuple[float, float], ...]
    pairs: tuple[PairResult, ...]
    nominal_um_per_px: float
    ruler_pitch_um: float
    width_px: int
    height_px: int


def _fit_lines(images, pitch_px: float, max_line_frames: int, check_cancel):
    """Return per frame (index, LinePoints) for up to max_line_frames evenly spaced frames with ruler lines."""
    picks = np.unique(np.linspace(0, len(images) - 1, max(1, min(max_line_frames, len(images)))).round())
    out = []
    for i in picks.astype(int):
        check_cancel()
        try:
            out.append((int(i), extract_line_points(image=images[i], pitch_px=pitch_px)))
        except ValueError:
            continue
    if not out:
        raise CalibrationDataError(f"no ruler lines found in any of frames {picks.astype(int).tolist()} "
                                   f"(ruler pitch {pitch_px:.1f} px at the nominal scale)")
    return out


def fit_paper_model(*, images, positions_um, nominal_um_per_px: float, ruler_pitch_um: float,
                    features=None, registrations=None, camera_pixel_um: float | None = None,
                    objective_magnification: float | None = None, max_line_frames: int = 6,
                    sift_downscale: int = 2, check_cancel: Callable[[], None] = lambda: None) -> PaperModel:
    """Return paper 000's model from a capture, every coefficient as Hao et al. (2023) define it.

    Implements paper 000's eq. 3 and 9 (radial distortion k and principal point by Levenberg–Marquardt on
    line straightness), eq. 10 (homography from points and lines) and its decomposition with eq. 5–6 (M, M′),
    eq. 11 (camera deflection θ from SIFT + RANSAC registrations of consecutive frames), eq. 12 (Δx±, Δy±) and
    eq. 13 (μ per quadrant), with the readings of docs/paper-notes.md, paper 000, decisions 1–11.

    Parameters
    ----------
    images : FrameSource (a list of arrays is one) of (H, W) ndarray
        The N frames in capture order (grayscale); only the line frames (and, without features, every frame for
        SIFT) are read, one at a time.
    positions_um : (N, 2) array_like
        Commanded stage position of each frame, µm.
    nominal_um_per_px : float
        Nominal scale, µm per px (> 0): the prior shift of each pair and the ruler pitch in px.
    ruler_pitch_um : float
        Ruler pitch, µm (> 0).
    features : sequence of FrameFeatures, optional
        SIFT features per frame (N entries), if already detected; else detected here.
    registrations : sequence of PairRegistration or None, optional
        Registrations of the N − 1 consecutive pairs (on distorted keypoints; each shift is re-estimated from
        its eq. 3-corrected inliers); None entries count as failed. Without them the pairs are registered here.
    camera_pixel_um, objective_magnification : float, optional
        Camera pixel pitch (µm) and objective magnification, which eq. 5–6 need for M and M′.
    max_line_frames : int, optional
        Frames (evenly spaced) whose ruler lines enter eq. 9.
    sift_downscale : int, optional
        SIFT runs on frames reduced by this factor (keypoints in full-frame px).
    check_cancel : callable(), optional
        Called before each line frame is read; whatever it raises stops the fit.

    Returns
    -------
    PaperModel
        fx, fy (px per µm), u0, v0 (px, ours and the paper's corner-counted), k (px⁻², and k·(half diagonal)²),
        M, M′, R, t (µm), δx, δy (µm), θ (°) with its spread, Δx±, Δy± (px and relative), μ per quadrant,
        and every pair's registration (px).

    Raises
    ------
    CalibrationInputError
        Bad shapes or non-positive scales (`field` names the argument).
    CalibrationDataError
        No ruler lines in any line frame; no registered X or Y pair of consecutive frames, so that θ (eq. 11)
        cannot be measured.
    """
    pos = np.asarray(positions_um, np.float64)
    n = len(images)
    if n < 2 or pos.shape != (n, 2) or not np.all(np.isfinite(pos)):
        raise CalibrationInputError(f"positions_um must be finite (N, 2) with N = {n} ≥ 2 frames, got {pos.shape}",
                                    field="positions_um")
    if not (nominal_um_per_px > 0 and ruler_pitch_um > 0):
        raise CalibrationInputError("nominal_um_per_px and ruler_pitch_um must be > 0", field="nominal_um_per_px")
    if features is not None and len(features) != n:
        raise CalibrationInputError(f"features must have one entry per frame ({n}), got {len(features)}",
                                    field="features")
    if registrations is not None and len(registrations) != n - 1:
        raise CalibrationInputError(f"registrations must have one entry per consecutive pair ({n - 1}), got "
                                    f"{len(registrations)}", field="registrations")
    h_px, w_px = np.asarray(images[0]).shape[:2]
    pitch_px = ruler_pitch_um / nominal_um_per_px
    # Table 1: distortion over the line frames, homography on the first of them.
    lines = _fit_lines(images, pitch_px, max_line_frames, check_cancel)
    offs = np.cumsum([0] + [int(lp.line_index.max()) + 1 for _, lp in lines[:-1]])
    dist = fit_paper_distortion(points_px=np.concatenate([lp.points_px for _, lp in lines]),
                                line_ids=np.concatenate([lp.line_index + o for (_, lp), o in zip(lines, offs)]),
                                width_px=w_px, height_px=h_px)
    lp0 = lines[0][1]
    rh = fit_ruler_homography(points_px=undistort_points(points_px=lp0.points_px, distortion=dist),
                              family=lp0.family, line_index=lp0.line_index, grid_index=lp0.grid_index,
                              pitch_um=ruler_pitch_um, width_px=w_px, height_px=h_px)
    dec = decompose_homography(homography=rh.homography, u0_px=dist.u0_px, v0_px=dist.v0_px,
                               camera_pixel_um=camera_pixel_um, objective_magnification=objective_magnification)
    fx, fy = dec.fx_px_per_um, dec.fy_px_per_um
    # Tables 2–3 from the consecutive pairs (content shifts in ideal px).
    registrations, shifts = register_consecutive_pairs(
        images=images, positions_um=pos, nominal_um_per_px=nominal_um_per_px, pitch_px=pitch_px, distortion=dist,
        features=features, registrations=registrations, sift_downscale=sift_downscale)
    terms = measure_pair_terms(registrations=registrations, shifts=shifts, positions_um=pos, fx_px_per_um=fx,
                               fy_px_per_um=fy)
    return PaperModel(
        fx_px_per_um=fx, fy_px_per_um=fy, u0_px=dist.u0_px, v0_px=dist.v0_px, u0_corner_px=dist.u0_corner_px,
        v0_corner_px=dist.v0_corner_px, k_per_px2=dist.k_per_px2, k1_half_diagonal=dist.k1_half_diagonal,
        magnification=dec.magnification, magnification_ratio=dec.magnification_ratio,
        rotation=tuple(map(tuple, dec.rotation.tolist())), translation_um=tuple(dec.translation_um.tolist()),
        delta_x_um=dec.delta_x_um, delta_y_um=dec.delta_y_um, ruler_rotation_deg=dec.rotation_deg,
        homography=tuple(map(tuple, rh.homography.tolist())), distortion_rms_px=dist.rms_after_px,
        nominal_um_per_px=float(nominal_um_per_px), ruler_pitch_um=float(ruler_pitch_um), width_px=int(w_px),
        height_px=int(h_px), **terms)


_UNITLESS = {"rotation": "rotation_matrix", "homography": "homography_px_per_um", "flip": "flip",
             "mu_quadrants": "mu_quadrants_q1_to_q4_x_y"}


def model_to_dict(model: PaperModel) -> dict:
    """Return the model as plain JSON-able data, units in the keys."""
    data = asdict(model)
    out = {_UNITLESS.get(k, k): v for k, v in data.items() if k not in ("pairs", "width_px", "height_px")}
    out["image_width_px"], out["image_height_px"] = model.width_px, model.height_px
    out["pairs"] = [{("direction_sign" if k == "direction" else k): v for k, v in p.items()} for p in data["pairs"]]
    return to_jsonable(out)
