"""Paper 000's Tables 2–3 from the consecutive frame pairs of a capture: θ (eq. 11), Δ per direction (eq. 12)
and μ per quadrant (eq. 13). Our reading of the paper: docs/paper-notes.md, decisions 8–11 and 14.

- θ = arctan(dy/dx) per +X/−X pair, averaged. A Y pair gives arctan(−dx/dy), reported apart (theta_y_deg).
- Δ per pair: the displacement measured along the travel's image direction (θ compensated) minus the
  commanded step in px at the ruler's scale (fx, fy), averaged per direction; delta_*_rel = Δ / commanded px.
- μ per quadrant: (1 + Δx±_rel, 1 + Δy±_rel). `flip` (not in the paper) is read from the Y pairs so that a
  mirrored camera is not mistaken for a 180° error.
"""

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rigcal.calibration.errors import CalibrationDataError
from rigcal.calibration.grid.keypoint_registration import PairRegistration, register_pair
from rigcal.calibration.grid.paper.distortion import PaperDistortion, undistort_points
from rigcal.calibration.grid.sift import FrameFeatures, detect_features

_AXIAL_TOL = 1e-9


@dataclass(frozen=True)
class PairResult:
    """One pair of consecutive frames: the commanded step, the registration and its eq. 11 / eq. 12 terms."""

    index_a: int
    index_b: int
    axis: str
    direction: int
    command_um: float
    dx_px: float
    dy_px: float
    n_inliers: int
    ok: bool
    reason: str
    theta_deg: float
    measured_px: float
    theoretical_px: float
    delta_px: float


def compute_theta_deg(*, dx_px: float, dy_px: float) -> float:
    """Return eq. 11's deflection θ = arctan(dy/dx) in degrees."""
    if dx_px == 0:
        raise CalibrationDataError("eq. 11 needs dx ≠ 0 (an X pair)")
    return float(np.degrees(np.arctan(dy_px / dx_px)))


def compute_quadrant_mu(*, delta_xp: float, delta_xm: float, delta_yp: float, delta_ym: float,
                        beta_rad: float) -> float:
    """Return eq. 13 as printed (expanded form): (1 + Δx±) cos β + (1 + Δy±) sin β for β's quadrant."""
    c, s = np.cos(beta_rad), np.sin(beta_rad)
    dx = delta_xp if c >= 0 else delta_xm
    dy = delta_yp if s >= 0 else delta_ym
    return float((1.0 + dx) * c + (1.0 + dy) * s)


def rotation_2d(theta_deg: float) -> np.ndarray:
    """Return the 2-D rotation by θ (with v down: positive turns content clockwise on screen)."""
    t = np.radians(theta_deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def _register(fa: FrameFeatures, fb: FrameFeatures, prior: np.ndarray, pitch_px: float) -> PairRegistration:
    """Return a registration gated by the commanded shift, then by its mirror in v, then unguided."""
    gate = 0.2 * float(np.hypot(*prior)) + 0.25 * pitch_px
    reg = None
    for guess in (prior, prior * np.array([1.0, -1.0]), None):
        if guess is None:
            reg = register_pair(features_a=fa, features_b=fb)
        elif np.hypot(*guess) > 0:
            reg = register_pair(features_a=fa, features_b=fb, prior_shift_px=guess, gate_px=gate)
        if reg is not None and reg.ok:
            return reg
    assert reg is not None  # the unguided try always runs last
    return reg


def _undistorted_shift(reg: PairRegistration, dist: PaperDistortion) -> tuple[float, float]:
    """Return the translation re-estimated from the inliers after eq. 3 correction."""
    if not reg.ok or len(reg.points_a_px) == 0:
        return reg.dx_px, reg.dy_px
    d = undistort_points(points_px=reg.points_b_px, distortion=dist) - \
        undistort_points(points_px=reg.points_a_px, distortion=dist)
    return float(d[:, 0].mean()), float(d[:, 1].mean())


def register_consecutive_pairs(*, images, positions_um: np.ndarray, nominal_um_per_px: float, pitch_px: float,
                               distortion: PaperDistortion, features=None, registrations=None,
                               sift_downscale: int = 2) -> tuple[list[PairRegistration], list[tuple[float, float]]]:
    """Return the N − 1 consecutive pairs' registrations and their content shifts in ideal (eq. 3-corrected) px.

    Without `registrations` the pairs are registered here on undistorted keypoints (features detected here
    when not given); given ones are re-estimated from their undistorted inliers, and a None entry counts as
    a failed registration.
    """
    n = len(images)
    if registrations is None:
        if features is None:
            features = [detect_features(image=im, downscale=sift_downscale) for im in images]
        und = [replace(f, keypoints_px=undistort_points(points_px=f.keypoints_px, distortion=distortion)
                       .astype(np.float32)) for f in features]
        regs = [_register(und[i], und[i + 1], (positions_um[i + 1] - positions_um[i]) / nominal_um_per_px, pitch_px)
                for i in range(n - 1)]
        return regs, [(r.dx_px, r.dy_px) for r in regs]
    missing = PairRegistration(float("nan"), float("nan"), 0, 0, np.zeros((0, 2)), np.zeros((0, 2)), False,
                               "no registration given")
    regs = [missing if r is None else r for r in registrations]
    return regs, [_undistorted_shift(r, distortion) for r in regs]


def measure_pair_terms(*, registrations: list[PairRegistration], shifts: list[tuple[float, float]],
                       positions_um: np.ndarray, fx_px_per_um: float, fy_px_per_um: float) -> dict[str, Any]:
    """Return θ (eq. 11), flip, each pair's Δ (eq. 12), Δ per direction and μ per quadrant (eq. 13).

    The keys are PaperModel's fields of Tables 2–3: theta_deg, theta_std_deg and theta_y_deg (°), flip,
    delta_{xp,xm,yp,ym}_px (px) and _rel, mu_quadrants, and pairs (a PairResult per consecutive pair).

    Raises
    ------
    CalibrationDataError
        No registered X or Y pair, so that θ cannot be measured.
    """
    pos, fx, fy = positions_um, fx_px_per_um, fy_px_per_um
    raw = []
    for i, (reg, (dx, dy)) in enumerate(zip(registrations, shifts)):
        c = pos[i + 1] - pos[i]
        axis = "x" if abs(c[1]) <= _AXIAL_TOL * max(1.0, abs(c[0])) and c[0] != 0 else \
               "y" if abs(c[0]) <= _AXIAL_TOL * max(1.0, abs(c[1])) and c[1] != 0 else ""
        step = c[0] if axis == "x" else c[1] if axis == "y" else 0.0
        raw.append((i, axis, int(np.sign(step)), float(step), dx, dy, reg))
    good = [r for r in raw if r[6].ok and r[1] and (r[4] if r[1] == "x" else r[5]) != 0]
    th_x = [compute_theta_deg(dx_px=r[4], dy_px=r[5]) for r in good if r[1] == "x"]
    th_y = [float(np.degrees(np.arctan(-r[4] / r[5]))) for r in good if r[1] == "y"]
    if not th_x and not th_y:
        raise CalibrationDataError("no registered X or Y pair of consecutive frames: θ (eq. 11) cannot be measured")
    theta = float(np.mean(th_x)) if th_x else float(np.mean(th_y))
    rot = rotation_2d(theta)
    # flip (our addition): a +Y step moves content along −v' (v rotated by θ) on a mirrored camera
    along_v = [r[2] * (rot[:, 1] @ (r[4], r[5])) for r in good if r[1] == "y"]
    flip = bool(along_v and np.median(along_v) < 0)
    f_dir = {"x": float(np.hypot(fx * rot[0, 0], fy * rot[1, 0])),
             "y": float(np.hypot(fx * rot[0, 1], fy * rot[1, 1]))}
    e_dir = {"x": rot[:, 0], "y": rot[:, 1] * (-1.0 if flip else 1.0)}
    pairs = []
    for i, axis, sgn, step, dx, dy, reg in raw:
        ok = reg.ok and bool(axis) and (dx if axis == "x" else dy) != 0
        th = nan = float("nan")
        meas = theo = delta = nan
        if ok:
            th = compute_theta_deg(dx_px=dx, dy_px=dy) if axis == "x" else float(np.degrees(np.arctan(-dx / dy)))
            meas = float(sgn * (e_dir[axis] @ (dx, dy)))
            theo = abs(step) * f_dir[axis]
            delta = meas - theo
        pairs.append(PairResult(i, i + 1, axis, sgn, step, float(dx), float(dy), reg.n_inliers, ok,
                                reg.reason if axis else "not an axial move", th, meas, theo, delta))

    def mean_delta(axis: str, sgn: int) -> tuple[float, float]:
        sel = [p for p in pairs if p.ok and p.axis == axis and p.direction == sgn]
        if not sel:
            return float("nan"), 0.0
        return float(np.mean([p.delta_px for p in sel])), float(np.mean([p.delta_px / p.theoretical_px for p in sel]))

    (xp, xp_r), (xm, xm_r), (yp, yp_r), (ym, ym_r) = (mean_delta(a, s) for a, s in
                                                      (("x", 1), ("x", -1), ("y", 1), ("y", -1)))
    mu = ((1 + xp_r, 1 + yp_r), (1 + xm_r, 1 + yp_r), (1 + xm_r, 1 + ym_r), (1 + xp_r, 1 + ym_r))
    return {"theta_deg": theta, "theta_std_deg": float(np.std(th_x, ddof=1)) if len(th_x) > 1 else float("nan"),
            "theta_y_deg": float(np.mean(th_y)) if th_y else float("nan"), "flip": flip,
            "delta_xp_px": xp, "delta_xm_px": xm, "delta_yp_px": yp, "delta_ym_px": ym, "delta_xp_rel": xp_r,
            "delta_xm_rel": xm_r, "delta_yp_rel": yp_r, "delta_ym_rel": ym_r, "mu_quadrants": mu,
            "pairs": tuple(pairs)}
