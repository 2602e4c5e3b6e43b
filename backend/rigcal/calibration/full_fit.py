"""The full rig model: one nonlinear least-squares fit over overlap correspondences, ruler lines and the
stage model, with the true stage position of every frame as a parameter (a small bundle adjustment).

Residuals (each divided by its group's standard deviation, re-estimated from the data):
- correspondences in the overlap of frames i, j: U(u_j) − U(u_i) − J·(P_j − P_i)   [px]
- ruler line points of frame i: the ruler coordinate across the line, wrapped to ±pitch/2, of
  g = R(−φ)·(J⁻¹(U(u) − c) − P_i − o)   [µm]
- stage, for every frame including the first: P_i − M_i(stage errors, commands) − m   [µm]; its RMS is the
  repeatability σ. P_0 ≡ 0 fixes the gauge; the free offset m carries the first frame's own positioning
  noise, which would otherwise leak into every other frame's residual as a common bias.
U is the radial correction (radial.py), c the image centre.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix

from rigcal.calibration.levmar import solve_levmar
from rigcal.calibration.radial import RadialDistortion, undistort_points
from rigcal.calibration.stage_model import StageErrors, predict_positions

GLOBAL_NAMES = ("j11", "j12", "j21", "j22", "k1", "k2", "pp_u_px", "pp_v_px", "scale_xp", "scale_xm",
                "scale_yp", "scale_ym", "backlash_x_um", "backlash_y_um", "squareness_rad", "ruler_phi_rad",
                "ruler_ox_um", "ruler_oy_um", "stage_offset_x_um", "stage_offset_y_um")
NG = len(GLOBAL_NAMES)
IDX = {name: k for k, name in enumerate(GLOBAL_NAMES)}


@dataclass(frozen=True)
class FitData:
    """Observations of one capture, stacked: correspondences, line points, commands."""

    width_px: int
    height_px: int
    commands_um: np.ndarray          # (N, 2) relative command before each frame; row 0 is (0, 0)
    start_dir: tuple[int, int]
    corr_i: np.ndarray               # (K,) frame index of the first point
    corr_j: np.ndarray
    pts_i_px: np.ndarray             # (K, 2) distorted pixels
    pts_j_px: np.ndarray
    line_frame: np.ndarray           # (L,) frame index
    line_pts_px: np.ndarray          # (L, 2)
    line_family: np.ndarray          # (L,) 0: constant ruler x, 1: constant ruler y
    ruler_pitch_um: float | None
    nominal_um_per_px: float | None = None  # without a ruler, J is held at this scale (no shear)


@dataclass(frozen=True)
class FitResult:
    """Fitted values, their covariance and per-group residual statistics."""

    x: np.ndarray
    cov: np.ndarray
    free: np.ndarray
    sigma_corr_px: float
    sigma_line_um: float
    sigma_stage_um: float
    corr_keep: np.ndarray
    line_keep: np.ndarray
    n_frames: int
    rms: dict = field(default_factory=dict)


def _unpack(x: np.ndarray, n_frames: int):
    g = x[:NG]
    J = g[0:4].reshape(2, 2)
    positions = np.vstack([np.zeros(2), x[NG:].reshape(n_frames - 1, 2)])
    return g, J, positions


def _distortion(g: np.ndarray, data: FitData) -> RadialDistortion:
    return RadialDistortion(k1=g[4], k2=g[5], pp_u_px=g[6], pp_v_px=g[7],
                            r_norm_px=float(np.hypot(data.width_px, data.height_px) / 2.0))


def _stage(g: np.ndarray) -> StageErrors:
    return StageErrors(*g[8:15])


def _apply_2x2(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return v @ M.T for v of shape (n, 2), elementwise."""
    return np.column_stack([M[0, 0] * v[:, 0] + M[0, 1] * v[:, 1], M[1, 0] * v[:, 0] + M[1, 1] * v[:, 1]])


def _wrap(value: np.ndarray, pitch: float) -> np.ndarray:
    return (value + pitch / 2.0) % pitch - pitch / 2.0


def _residual_groups(x: np.ndarray, data: FitData, corr_keep: np.ndarray, line_keep: np.ndarray):
    n = len(data.commands_um)
    g, J, positions = _unpack(x, n)
    dist = _distortion(g, data)
    ui = undistort_points(points_px=data.pts_i_px[corr_keep], distortion=dist)
    uj = undistort_points(points_px=data.pts_j_px[corr_keep], distortion=dist)
    dp = positions[data.corr_j[corr_keep]] - positions[data.corr_i[corr_keep]]
    # 2×2 maps on tall arrays by hand: BLAS would thread them, and thread start-up dominates under load.
    r_corr = (uj - ui - _apply_2x2(J, dp)).ravel()
    r_line = np.zeros(0)
    if data.ruler_pitch_um and line_keep.any():
        centre = np.array([(data.width_px - 1) / 2.0, (data.height_px - 1) / 2.0])
        ideal = undistort_points(points_px=data.line_pts_px[line_keep], distortion=dist)
        sample = _apply_2x2(np.linalg.inv(J), ideal - centre) - positions[data.line_frame[line_keep]]
        phi = g[IDX["ruler_phi_rad"]]
        rel = sample - g[16:18]
        gx = np.cos(phi) * rel[:, 0] + np.sin(phi) * rel[:, 1]
        gy = -np.sin(phi) * rel[:, 0] + np.cos(phi) * rel[:, 1]
        across = np.where(data.line_family[line_keep] == 0, gx, gy)
        r_line = _wrap(across, data.ruler_pitch_um)
    model = predict_positions(commands_um=data.commands_um, errors=_stage(g), start_dir=data.start_dir)
    r_stage = (positions - model - g[18:20]).ravel()
    if _scale_from_nominal(data):
        # No ruler: camera and stage scale cannot be told apart, so J is held to a rotation (and flip) at
        # the nominal µm per pixel and the stage errors are reported relative to it.
        s = data.nominal_um_per_px
        penalty = 1e7 * np.array([np.hypot(*J[:, 0]) * s - 1, np.hypot(*J[:, 1]) * s - 1, J[:, 0] @ J[:, 1] * s * s])
        r_stage = np.concatenate([r_stage, penalty * 0.05])  # in µm-equivalents of the stage group's σ scale
    return r_corr, r_line, r_stage


def _scale_from_nominal(data: FitData) -> bool:
    return not (data.ruler_pitch_um and len(data.line_frame)) and bool(data.nominal_um_per_px)


def _sparsity(data: FitData, corr_keep: np.ndarray, line_keep: np.ndarray, free: np.ndarray, n_lines: int):
    """Which parameters each residual depends on (globals by group, P only of the frames involved)."""
    n = len(data.commands_um)
    ci, cj = data.corr_i[corr_keep], data.corr_j[corr_keep]
    lf = data.line_frame[line_keep] if n_lines else np.zeros(0, int)
    rows, cols = [], []

    def add(row_idx: np.ndarray, col_idx: np.ndarray) -> None:
        rr, cc = np.meshgrid(row_idx, col_idx, indexing="ij")
        rows.append(rr.ravel())
        cols.append(cc.ravel())

    def add_frames(row_idx: np.ndarray, frames: np.ndarray) -> None:
        ok = frames > 0
        for c in (0, 1):
            rows.append(row_idx[ok])
            cols.append(NG + 2 * (frames[ok] - 1) + c)

    corr_rows = np.arange(2 * len(ci))
    add(corr_rows, np.arange(8))
    for frames in (ci, cj):
        add_frames(corr_rows, np.repeat(frames, 2))
    base = 2 * len(ci)
    line_rows = base + np.arange(n_lines)
    add(line_rows, np.r_[0:8, 15:18])
    add_frames(line_rows, lf)
    base += n_lines
    stage_rows = base + np.arange(2 * n)
    add(stage_rows, np.r_[8:15, 18:20])
    rows.append(stage_rows[2:])
    cols.append(NG + np.arange(2 * (n - 1)))
    n_rows = base + 2 * n
    if _scale_from_nominal(data):
        add(n_rows + np.arange(3), np.arange(4))
        n_rows += 3
    r, c = np.concatenate(rows), np.concatenate(cols)
    S = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n_rows, NG + 2 * (n - 1)))
    return S.tocsc()[:, np.flatnonzero(free)]


# Finite-difference steps per global parameter (J, k1, k2, pp, scales, backlash, γ, φ, o); 1e-4 µm for P.
_STEPS = np.array([1e-7] * 4 + [1e-7, 1e-7, 1e-4, 1e-4] + [1e-8] * 4 + [1e-4, 1e-4, 1e-8, 1e-8, 1e-4, 1e-4]
                  + [1e-4, 1e-4])


def _column_groups(S) -> list[np.ndarray]:
    """Greedy colouring: columns that share no residual row can be perturbed together."""
    S = S.tocsc()
    groups: list[tuple[list[int], np.ndarray]] = []
    for col in range(S.shape[1]):
        rows = S.indices[S.indptr[col]:S.indptr[col + 1]]
        for members, used in groups:
            if not used[rows].any():
                members.append(col)
                used[rows] = True
                break
        else:
            used = np.zeros(S.shape[0], dtype=bool)
            used[rows] = True
            groups.append(([col], used))
    return [np.array(m) for m, _ in groups]


def _fd_jacobian(fun, xf: np.ndarray, steps: np.ndarray, S, groups: list[np.ndarray]) -> np.ndarray:
    """Dense Jacobian by forward differences over column groups (the exact damped steps need it dense)."""
    f0 = fun(xf)
    jac = np.zeros((len(f0), len(xf)))
    S = S.tocsc()
    for cols in groups:
        xp = xf.copy()
        xp[cols] += steps[cols]
        df = fun(xp) - f0
        for col in cols:
            rows = S.indices[S.indptr[col]:S.indptr[col + 1]]
            jac[rows, col] = df[rows] / steps[col]
    return jac


def _solve(x0: np.ndarray, data: FitData, free: np.ndarray, sig: tuple[float, float, float],
           corr_keep: np.ndarray, line_keep: np.ndarray):
    def fun(xf: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = xf
        rc, rl, rs = _residual_groups(x, data, corr_keep, line_keep)
        return np.concatenate([rc / sig[0], rl / sig[1], rs / sig[2]])

    n_lines = int(line_keep.sum()) if data.ruler_pitch_um else 0
    sparsity = _sparsity(data, corr_keep, line_keep, free, n_lines)
    groups = _column_groups(sparsity)
    steps = np.concatenate([_STEPS, np.full(len(x0) - NG, 1e-4)])[free]
    res = solve_levmar(fun=fun, jac=lambda xf: _fd_jacobian(fun, xf, steps, sparsity, groups), x0=x0[free])
    x = x0.copy()
    x[free] = res.x
    return x, res.jac


def _robust_sigma(r: np.ndarray, floor: float) -> float:
    if r.size == 0:
        return floor
    return max(1.4826 * float(np.median(np.abs(r - np.median(r)))), floor)


def fit_full_model(*, data: FitData, x0: np.ndarray, free: np.ndarray, rounds: int = 2,
                   sigmas: tuple[float, float, float] = (0.05, 0.1, 0.05)) -> FitResult:
    """Fit the joint model; after each round the group σ's are re-estimated and > 4σ outliers dropped."""
    corr_keep = np.ones(len(data.corr_i), dtype=bool)
    line_keep = np.ones(len(data.line_frame), dtype=bool)
    sig, x = sigmas, x0.copy()
    for _ in range(rounds):
        used_keep = (corr_keep, line_keep)
        x, jac = _solve(x, data, free, sig, corr_keep, line_keep)
        used_sig = sig
        corr_keep, line_keep, sig = _reject_outliers(x, data, corr_keep, line_keep)
    corr_keep, line_keep = used_keep
    rc, rl, rs = _residual_groups(x, data, corr_keep, line_keep)
    final = (float(np.sqrt(np.mean(rc**2))) if rc.size else used_sig[0],
             float(np.sqrt(np.mean(rl**2))) if rl.size else used_sig[1],
             max(float(np.sqrt(np.sum(rs**2) / max(rs.size - 9, 1))), 1e-4))
    # The Jacobian was weighted with the σ's of the last solve; reweight its rows to the final σ's so that
    # the covariance matches the scatter the data actually show.
    scale = np.concatenate([np.full(rc.size, used_sig[0] / final[0]), np.full(rl.size, used_sig[1] / final[1]),
                            np.full(rs.size, used_sig[2] / final[2])])
    jw = jac * scale[:, None]
    cov_free = np.linalg.pinv(jw.T @ jw)
    cov = np.zeros((len(x), len(x)))
    idx = np.flatnonzero(free)
    cov[np.ix_(idx, idx)] = cov_free
    return FitResult(x=x, cov=cov, free=free, sigma_corr_px=final[0], sigma_line_um=final[1],
                     sigma_stage_um=final[2], corr_keep=corr_keep, line_keep=line_keep,
                     n_frames=len(data.commands_um), rms={"corr_px": final[0], "line_um": final[1],
                                                         "stage_um": final[2]})


def _reject_outliers(x, data, corr_keep, line_keep):
    rc, rl, rs = _residual_groups(x, data, corr_keep, line_keep)
    s_c = _robust_sigma(rc, 1e-3)
    s_l = _robust_sigma(rl, 1e-3)
    s_s = max(float(np.sqrt(np.mean(rs**2))) if rs.size else 0.05, 1e-4)
    new_corr = corr_keep.copy()
    bad = np.abs(rc.reshape(-1, 2)).max(axis=1) > 4 * s_c
    new_corr[np.flatnonzero(corr_keep)[bad]] = False
    new_line = line_keep.copy()
    if rl.size:
        new_line[np.flatnonzero(line_keep)[np.abs(rl) > 4 * s_l]] = False
    return new_corr, new_line, (s_c, s_l, s_s)
