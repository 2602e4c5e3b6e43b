"""Residuals of the full-model fit and their exact Jacobian (docs/full-model.md, "Observations and the fit").

Groups, unweighted (full_fit.py weights them):
- correspondences in the overlap of frames i, j: U(u_j) − U(u_i) − J·(P_j − P_i)   [px]
- ruler line points of frame i: the ruler coordinate across the line, wrapped to ±pitch/2, of
  g = R(−φ)·(J⁻¹(U(u) − c) − P_i − o)   [µm]
- stage, for every frame including the first: P_i − M_i(stage errors, commands) − m   [µm]
- priors and constraints: the principal point's Gaussian prior (pp − c)/σ_pp, and without a ruler J held to
  the nominal scale (no shear).
U is the lens model (lens.py), c the image centre, P_0 ≡ 0 (the gauge).
The Jacobian is analytic except for the stage parameters (central differences on the stage group alone):
a forward-difference Jacobian needed ~25 evaluations of the whole residual per iteration.
"""

from dataclasses import dataclass, replace

import numpy as np

from rigcal.calibration.grid.lens import LENS_TERMS, LensModel, basis_fields, undistort_points
from rigcal.calibration.grid.stage_model import StageErrors, predict_positions

J_NAMES = ("j11", "j12", "j21", "j22")
STAGE_NAMES = ("scale_xp", "scale_xm", "scale_yp", "scale_ym", "backlash_x_um", "backlash_y_um", "start_play_x_um",
               "start_play_y_um", "squareness_rad")
TAIL_NAMES = ("ruler_phi_rad", "ruler_ox_um", "ruler_oy_um", "stage_offset_x_um", "stage_offset_y_um")
_STAGE_STEPS = np.array([1e-6, 1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3, 1e-3, 1e-7])
NOMINAL_WEIGHT = 1e7  # J held to the nominal scale within ~1e-7 (relative) when no ruler fixes the scale
_PP_STEP_PX = 1e-3


@dataclass(frozen=True)
class Layout:
    """Where each global parameter sits in the parameter vector for one lens-model kind."""

    kind: str
    names: tuple[str, ...]

    @property
    def idx(self) -> dict:
        """Return name → position."""
        return {n: k for k, n in enumerate(self.names)}

    @property
    def n_globals(self) -> int:
        """Return the number of global parameters (the frame positions follow them)."""
        return len(self.names)

    @property
    def lens(self) -> slice:
        """Return the slice of the lens coefficients."""
        return slice(4, 4 + len(LENS_TERMS[self.kind]))


def make_layout(kind: str) -> Layout:
    """Return the parameter layout: J, lens coefficients, pp, stage, ruler, stage offset, then positions."""
    return Layout(kind, J_NAMES + LENS_TERMS[kind] + ("pp_u_px", "pp_v_px") + STAGE_NAMES + TAIL_NAMES)


@dataclass(frozen=True)
class FitData:
    """Observations of one capture, stacked: correspondences, line points, commands."""

    width_px: int
    height_px: int
    commands_um: np.ndarray          # (N, 2) relative command before each frame; row 0 is (0, 0)
    start_dir: tuple[int, int]       # approach direction per axis before frame 0; 0 = unknown
    corr_i: np.ndarray               # (K,) frame index of the first point
    corr_j: np.ndarray
    pts_i_px: np.ndarray             # (K, 2) distorted pixels
    pts_j_px: np.ndarray
    line_frame: np.ndarray           # (L,) frame index
    line_pts_px: np.ndarray          # (L, 2)
    line_family: np.ndarray          # (L,) 0: constant ruler x, 1: constant ruler y
    ruler_pitch_um: float | None
    nominal_um_per_px: float | None = None  # without a ruler, J is held at this scale (no shear)
    corr_sigma_px: np.ndarray | None = None  # (K,) per-axis σ of u_j − u_i that the image noise predicts
    ruler_stated_pitch_um: float | None = None  # the pitch the capture states, whether or not lines were found

    @property
    def centre_px(self) -> np.ndarray:
        """Return the image centre ((W−1)/2, (H−1)/2)."""
        return np.array([(self.width_px - 1) / 2.0, (self.height_px - 1) / 2.0])

    @property
    def r_norm_px(self) -> float:
        """Return the half image diagonal, which normalises the lens coordinates."""
        return float(np.hypot(self.width_px, self.height_px) / 2.0)

    @property
    def has_ruler(self) -> bool:
        """Return whether ruler lines constrain the fit."""
        return bool(self.ruler_pitch_um and len(self.line_frame))

    @property
    def scale_from_nominal(self) -> bool:
        """Return whether J is held to the nominal scale (no ruler in view)."""
        return not self.has_ruler and bool(self.nominal_um_per_px)


def lens_from_vector(x: np.ndarray, layout: Layout, data: FitData) -> LensModel:
    """Return the lens model held by a parameter vector."""
    idx = layout.idx
    return LensModel(kind=layout.kind, coefficients=tuple(float(v) for v in x[layout.lens]),
                     pp_u_px=float(x[idx["pp_u_px"]]), pp_v_px=float(x[idx["pp_v_px"]]), r_norm_px=data.r_norm_px)


def stage_from_vector(x: np.ndarray, layout: Layout) -> tuple[StageErrors, tuple[float, float]]:
    """Return the stage errors and the start play per axis (µm, +b/2: taken up in +) of a parameter vector."""
    idx = layout.idx
    s = [float(x[idx[n]]) for n in STAGE_NAMES]
    return StageErrors(*s[:6], squareness_rad=s[8]), (s[6], s[7])  # type: ignore[misc]  # mypy cannot count s[:6]


def positions_from_vector(x: np.ndarray, layout: Layout, n_frames: int) -> np.ndarray:
    """Return the true stage positions (N, 2) µm; P_0 ≡ 0."""
    return np.vstack([np.zeros(2), x[layout.n_globals:].reshape(n_frames - 1, 2)])


def _wrap(value: np.ndarray, pitch: float) -> np.ndarray:
    return (value + pitch / 2.0) % pitch - pitch / 2.0


def _lens_partials(pts: np.ndarray, lens: LensModel, pp_free: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return U(pts), ∂U/∂coefficients (n, 2, t) and ∂U/∂pp (n, 2, 2; central differences, zero if fixed)."""
    basis = basis_fields(points_px=pts, kind=lens.kind, pp_px=lens.pp_px, r_norm_px=lens.r_norm_px)
    ideal = pts + basis @ np.asarray(lens.coefficients, dtype=float)
    d_pp = np.zeros(pts.shape + (2,))
    if pp_free:
        for c, name in ((0, "pp_u_px"), (1, "pp_v_px")):
            hi = replace(lens, **{name: getattr(lens, name) + _PP_STEP_PX})
            lo = replace(lens, **{name: getattr(lens, name) - _PP_STEP_PX})
            d_pp[..., c] = (undistort_points(points_px=pts, distortion=hi)
                            - undistort_points(points_px=pts, distortion=lo)) / (2 * _PP_STEP_PX)
    return ideal, basis, d_pp


def _frame_columns(frames: np.ndarray, n_globals: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the rows with a free position (frame > 0) and the column of that frame's x."""
    ok = np.flatnonzero(frames > 0)
    return ok, n_globals + 2 * (frames[ok] - 1)


def correspondence_block(x, data: FitData, layout: Layout, keep: np.ndarray, pp_free: bool, jac: bool):
    """Return the correspondence residuals (2K,) px and, with jac, their Jacobian (2K, n_params)."""
    n = len(data.commands_um)
    J = x[:4].reshape(2, 2)
    P = positions_from_vector(x, layout, n)
    lens = lens_from_vector(x, layout, data)
    fi, fj = data.corr_i[keep], data.corr_j[keep]
    ua, ba, pa = _lens_partials(data.pts_i_px[keep], lens, pp_free and jac)
    ub, bb, pb = _lens_partials(data.pts_j_px[keep], lens, pp_free and jac)
    dp = P[fj] - P[fi]
    # 2×2 maps on tall arrays by hand: BLAS would thread them, and thread start-up dominates under load.
    r = np.column_stack([ub[:, 0] - ua[:, 0] - J[0, 0] * dp[:, 0] - J[0, 1] * dp[:, 1],
                         ub[:, 1] - ua[:, 1] - J[1, 0] * dp[:, 0] - J[1, 1] * dp[:, 1]])
    if not jac:
        return r.ravel(), None
    idx = layout.idx
    D = np.zeros((len(fi), 2, len(x)))
    D[:, 0, 0], D[:, 0, 1], D[:, 1, 2], D[:, 1, 3] = -dp[:, 0], -dp[:, 1], -dp[:, 0], -dp[:, 1]
    D[:, :, layout.lens] = bb - ba
    D[:, :, idx["pp_u_px"]:idx["pp_v_px"] + 1] = pb - pa
    for frames, sign in ((fj, -1.0), (fi, 1.0)):
        rows, col = _frame_columns(frames, layout.n_globals)
        D[rows, :, col] += sign * J[:, 0]
        D[rows, :, col + 1] += sign * J[:, 1]
    return r.ravel(), D.reshape(2 * len(fi), len(x))


def line_block(x, data: FitData, layout: Layout, keep: np.ndarray, pp_free: bool, jac: bool):
    """Return the ruler-line residuals (L,) µm and, with jac, their Jacobian (L, n_params)."""
    if not data.has_ruler or not keep.any():
        return np.zeros(0), (np.zeros((0, len(x))) if jac else None)
    n = len(data.commands_um)
    idx = layout.idx
    J = x[:4].reshape(2, 2)
    K = np.linalg.inv(J)
    P = positions_from_vector(x, layout, n)
    lens = lens_from_vector(x, layout, data)
    frames, family = data.line_frame[keep], data.line_family[keep]
    ideal, basis, d_pp = _lens_partials(data.line_pts_px[keep], lens, pp_free and jac)
    w = ideal - data.centre_px
    s_cam = np.column_stack([K[0, 0] * w[:, 0] + K[0, 1] * w[:, 1], K[1, 0] * w[:, 0] + K[1, 1] * w[:, 1]])
    phi = x[idx["ruler_phi_rad"]]
    rel = s_cam - P[frames] - x[idx["ruler_ox_um"]:idx["ruler_oy_um"] + 1]
    c, s = np.cos(phi), np.sin(phi)
    fam0 = family == 0
    e = np.where(fam0[:, None], [c, s], [-s, c])  # the ruler axis across the line, in the lab
    assert data.ruler_pitch_um is not None  # line points exist only where a ruler pitch is known
    r = _wrap(np.sum(e * rel, axis=1), data.ruler_pitch_um)
    if not jac:
        return r, None
    D = np.zeros((len(r), len(x)))
    q = e @ K  # ∂r/∂(ideal pixel)
    for a in (0, 1):
        for b in (0, 1):
            D[:, 2 * a + b] = -q[:, a] * s_cam[:, b]
    D[:, layout.lens] = np.einsum("la,lat->lt", q, basis)
    D[:, idx["pp_u_px"]:idx["pp_v_px"] + 1] = np.einsum("la,lab->lb", q, d_pp)
    de = np.where(fam0[:, None], [-s, c], [-c, -s])
    D[:, idx["ruler_phi_rad"]] = np.sum(de * rel, axis=1)
    D[:, idx["ruler_ox_um"]:idx["ruler_oy_um"] + 1] = -e
    rows, col = _frame_columns(frames, layout.n_globals)
    D[rows, col] = -e[rows, 0]
    D[rows, col + 1] = -e[rows, 1]
    return r, D


def _stage_model(g: np.ndarray, data: FitData, layout: Layout) -> np.ndarray:
    stage, play = stage_from_vector(g, layout)
    # A stated start direction fixes the start play at ±b/2; an unknown one leaves it a parameter.
    return predict_positions(commands_um=data.commands_um, errors=stage, start_dir=data.start_dir,
                             start_play_um=(None if data.start_dir[0] else play[0],
                                            None if data.start_dir[1] else play[1]))


def stage_block(x, data: FitData, layout: Layout, jac: bool):
    """Return the stage residuals (2N,) µm, frame-major (x, y), and, with jac, their Jacobian (2N, n_params)."""
    n = len(data.commands_um)
    idx = layout.idx
    P = positions_from_vector(x, layout, n)
    offset = x[idx["stage_offset_x_um"]:idx["stage_offset_y_um"] + 1]
    r = (P - _stage_model(x, data, layout) - offset).ravel()
    if not jac:
        return r, None
    D = np.zeros((2 * n, len(x)))
    for name, step in zip(STAGE_NAMES, _STAGE_STEPS):
        k = idx[name]
        hi, lo = x.copy(), x.copy()
        hi[k] += step
        lo[k] -= step
        D[:, k] = -(_stage_model(hi, data, layout) - _stage_model(lo, data, layout)).ravel() / (2 * step)
    D[0::2, idx["stage_offset_x_um"]] = -1.0
    D[1::2, idx["stage_offset_y_um"]] = -1.0
    D[2:, layout.n_globals:] = np.eye(2 * (n - 1))
    return r, D


def prior_block(x, data: FitData, layout: Layout, pp_sigma_px: float | None, jac: bool):
    """Return the prior and constraint rows (already weighted): pp's Gaussian prior, the nominal scale."""
    idx = layout.idx
    rows, D = [], []
    if pp_sigma_px:
        for c, name in enumerate(("pp_u_px", "pp_v_px")):
            rows.append((x[idx[name]] - data.centre_px[c]) / pp_sigma_px)
            d = np.zeros(len(x))
            d[idx[name]] = 1.0 / pp_sigma_px
            D.append(d)
    if data.scale_from_nominal:
        # No ruler: camera and stage scale cannot be told apart, so J is held to a rotation (and flip) at the
        # nominal µm per pixel and the stage errors are reported relative to it.
        s = data.nominal_um_per_px
        j11, j12, j21, j22 = x[:4]
        n1, n2 = np.hypot(j11, j21), np.hypot(j12, j22)
        rows += [NOMINAL_WEIGHT * (n1 * s - 1), NOMINAL_WEIGHT * (n2 * s - 1),
                 NOMINAL_WEIGHT * (j11 * j12 + j21 * j22) * s * s]
        for grad in ((j11 * s / n1, 0, j21 * s / n1, 0), (0, j12 * s / n2, 0, j22 * s / n2),
                     (j12 * s * s, j11 * s * s, j22 * s * s, j21 * s * s)):
            d = np.zeros(len(x))
            d[:4] = NOMINAL_WEIGHT * np.array(grad)
            D.append(d)
    r = np.array(rows, dtype=float)
    if not jac:
        return r, None
    return r, (np.array(D) if D else np.zeros((0, len(x))))
