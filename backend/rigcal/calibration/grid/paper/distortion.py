"""Paper 000's radial distortion: k, u0, v0 and the line parameters αᵢ, φᵢ from line straightness (eq. 3, eq. 9).

Eq. 3 maps a distorted pixel (u, v) to its theoretical (ideal) pixel
    û = u + k (u − u0) r²,  v̂ = v + k (v − v0) r²,  r² = (u − u0)² + (v − v0)²  (px),
so k is in px⁻². Eq. 9 asks the corrected points of every ruler line i to satisfy
û cos αᵢ + v̂ sin αᵢ + φᵢ = 0 in the least-squares sense. For given (k, u0, v0) the best (αᵢ, φᵢ) of each
line is its total-least-squares fit in closed form, so Levenberg–Marquardt runs over (k, u0, v0) alone
with the lines solved inside every residual evaluation (variable projection): the minimum is that of
eq. 9 over all parameters, at a fraction of the cost when many lines from many frames are used.

Conventions: pixel centres at integers (docs/conventions.md); the paper counts from pixel corners, so its principal
point is ours + 0.5 px (u0_corner_px, v0_corner_px). k1_half_diagonal = k · (half diagonal)² is the same
distortion with r normalised by the half diagonal (the simulator's k1 when its k2 = 0).
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from rigcal.calibration.errors import CalibrationDataError, CalibrationInputError

_MIN_POINTS_PER_LINE = 5


@dataclass(frozen=True)
class PaperDistortion:
    """The fitted eq. 3 distortion (our pixel-centre convention), the eq. 9 line parameters and fit figures."""

    k_per_px2: float
    u0_px: float
    v0_px: float
    u0_corner_px: float
    v0_corner_px: float
    k1_half_diagonal: float
    k_std_per_px2: float
    u0_std_px: float
    v0_std_px: float
    line_ids: np.ndarray
    line_alpha_rad: np.ndarray
    line_phi_px: np.ndarray
    rms_before_px: float
    rms_after_px: float
    n_points: int
    n_lines: int
    width_px: int
    height_px: int
    converged: bool
    message: str


def compute_half_diagonal_px(*, width_px: int, height_px: int) -> float:
    """Return hypot(W, H) / 2, the radius that normalises k1_half_diagonal."""
    return float(np.hypot(width_px, height_px) / 2.0)


def _correct(pts: np.ndarray, k: float, u0: float, v0: float) -> np.ndarray:
    """Return eq. 3's theoretical points of distorted points."""
    d = pts - np.array([u0, v0])
    r2 = np.sum(d * d, axis=-1, keepdims=True)
    return pts + k * d * r2


def undistort_points(*, points_px, distortion: PaperDistortion) -> np.ndarray:
    """Return the theoretical (ideal) pixels of distorted pixels by eq. 3 (any shape (..., 2))."""
    pts = np.asarray(points_px, np.float64)
    if pts.ndim == 0 or pts.shape[-1] != 2:
        raise CalibrationInputError(f"points_px must have shape (..., 2), got {pts.shape}", field="points_px")
    return _correct(pts, distortion.k_per_px2, distortion.u0_px, distortion.v0_px)


def distort_points(*, points_px, distortion: PaperDistortion) -> np.ndarray:
    """Return the distorted pixels whose eq. 3 correction gives these ideal pixels (Newton on the radius)."""
    pts = np.asarray(points_px, np.float64)
    if pts.ndim == 0 or pts.shape[-1] != 2:
        raise CalibrationInputError(f"points_px must have shape (..., 2), got {pts.shape}", field="points_px")
    pp = np.array([distortion.u0_px, distortion.v0_px])
    d = pts - pp
    ru = np.hypot(d[..., 0], d[..., 1])
    k = distortion.k_per_px2
    r = ru.copy()
    for _ in range(50):
        slope = 1.0 + 3.0 * k * r * r
        if np.any(slope <= 0):
            raise CalibrationDataError("eq. 3 is not invertible this far from the principal point")
        step = (r * (1.0 + k * r * r) - ru) / slope
        r -= step
        if np.all(np.abs(step) < 1e-10):
            break
    scale = np.divide(r, ru, out=np.ones_like(r), where=ru > 0)
    return pp + d * scale[..., None]


def _line_fits(q: np.ndarray, inv: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return per line the eq. 9 (α, φ) of the total-least-squares line through its points."""
    cnt = np.bincount(inv, minlength=n).astype(np.float64)
    mx = np.bincount(inv, q[:, 0], n) / cnt
    my = np.bincount(inv, q[:, 1], n) / cnt
    dx, dy = q[:, 0] - mx[inv], q[:, 1] - my[inv]
    sxx, syy, sxy = (np.bincount(inv, a, n) for a in (dx * dx, dy * dy, dx * dy))
    # The normal is the eigenvector of the smaller eigenvalue of the scatter matrix.
    alpha = 0.5 * np.arctan2(2 * sxy, sxx - syy) + np.pi / 2
    alpha = (alpha + np.pi / 2) % np.pi - np.pi / 2  # (α, φ) and (α + π, −φ) are one line
    phi = -(mx * np.cos(alpha) + my * np.sin(alpha))
    return alpha, phi


def _residuals(q: np.ndarray, inv: np.ndarray, n: int) -> np.ndarray:
    """Return eq. 9's residuals û cos α + v̂ sin α + φ with every line at its best (α, φ)."""
    alpha, phi = _line_fits(q, inv, n)
    return q[:, 0] * np.cos(alpha)[inv] + q[:, 1] * np.sin(alpha)[inv] + phi[inv]


def fit_paper_distortion(*, points_px, line_ids, width_px: int, height_px: int,
                         fit_principal_point: bool = True) -> PaperDistortion:
    """Return k, u0, v0 and every line's (α, φ) by Levenberg–Marquardt on eq. 9 (distorted points in)."""
    pts = np.asarray(points_px, np.float64)
    ids = np.asarray(line_ids)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise CalibrationInputError(f"points_px must have shape (N, 2) with N > 0, got {pts.shape}", field="points_px")
    if ids.shape != (len(pts),):
        raise CalibrationInputError(f"line_ids must have shape ({len(pts)},), got {ids.shape}", field="line_ids")
    if not np.all(np.isfinite(pts)):
        raise CalibrationInputError("points_px contains non-finite values", field="points_px")
    if int(width_px) < 2 or int(height_px) < 2:
        raise CalibrationInputError(f"width_px and height_px must be ≥ 2, got {width_px}, {height_px}",
                                    field="width_px")
    uniq, inv, counts = np.unique(ids, return_inverse=True, return_counts=True)
    keep = counts[inv] >= _MIN_POINTS_PER_LINE
    pts, inv = pts[keep], inv[keep]
    uniq, inv = uniq[np.unique(inv)], np.unique(inv, return_inverse=True)[1]
    n = len(uniq)
    n_free = 3 if fit_principal_point else 1
    if n < 2 or len(pts) < 2 * n + n_free + 1:
        raise CalibrationDataError(f"eq. 9 needs at least 2 lines of ≥ {_MIN_POINTS_PER_LINE} points each; got {n} "
                                   "lines")
    hd = compute_half_diagonal_px(width_px=width_px, height_px=height_px)
    centre = np.array([(width_px - 1) / 2.0, (height_px - 1) / 2.0])

    def unpack(p):  # p = (k·hd², u0 − cx, v0 − cy): every parameter of order one
        u0, v0 = (centre + p[1:3]) if fit_principal_point else centre
        return p[0] / hd ** 2, float(u0), float(v0)

    def fun(p):
        return _residuals(_correct(pts, *unpack(p)), inv, n)

    p0 = np.zeros(n_free)
    before = fun(p0)
    sol = least_squares(fun, p0, method="lm", x_scale=np.r_[1e-3, np.full(n_free - 1, 1.0)], xtol=1e-12,
                        ftol=1e-12, gtol=1e-12)
    k, u0, v0 = unpack(sol.x)
    res = sol.fun
    dof = max(len(res) - n_free - 2 * n, 1)
    s2 = float(res @ res) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2  # profile covariance of (k·hd², u0, v0)
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        std = np.full(n_free, np.nan)
    std = np.r_[std, np.zeros(3 - n_free)]
    alpha, phi = _line_fits(_correct(pts, k, u0, v0), inv, n)
    return PaperDistortion(
        k_per_px2=float(k), u0_px=u0, v0_px=v0, u0_corner_px=u0 + 0.5, v0_corner_px=v0 + 0.5,
        k1_half_diagonal=float(k * hd ** 2), k_std_per_px2=float(std[0] / hd ** 2), u0_std_px=float(std[1]),
        v0_std_px=float(std[2]), line_ids=uniq, line_alpha_rad=alpha, line_phi_px=phi,
        rms_before_px=float(np.sqrt(np.mean(before ** 2))), rms_after_px=float(np.sqrt(np.mean(res ** 2))),
        n_points=len(pts), n_lines=n, width_px=int(width_px), height_px=int(height_px),
        converged=bool(sol.success), message=str(sol.message))
