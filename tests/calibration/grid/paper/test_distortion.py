"""Paper 000 eq. 3 / eq. 9: k, u0, v0 by Levenberg–Marquardt on line straightness, against the simulator."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

from rigcal.calibration.grid.paper.distortion import (
    PaperDistortion,
    compute_half_diagonal_px,
    distort_points,
    fit_paper_distortion,
    undistort_points,
)
from rigcal.calibration.lines import extract_line_points
from rigcal.devices.simulated.optics import principal_point_px, render_frame, undistort_px
from rigcal.devices.simulated.ruler import RulerPattern
from rigcal.devices.simulated.truth import get_preset

RULER = RulerPattern(seed=1)
HD = compute_half_diagonal_px(width_px=1200, height_px=900)


def _lines(optics, n_frames: int, noisy: bool = True):
    """Return stacked line points and frame-unique line ids of n rendered frames."""
    rng = np.random.default_rng(3)
    pts, ids, off = [], [], 0
    for i in range(n_frames):
        stage = np.array([37.0 * i + 3.3, -23.0 * i + 1.1])
        img = render_frame(optics=optics, stage_lab_um=stage, ruler=RULER, rng=rng if noisy else None)
        lp = extract_line_points(image=img, pitch_px=RULER.pitch_um / optics.um_per_px)
        pts.append(lp.points_px)
        ids.append(lp.line_index + off)
        off += int(lp.line_index.max()) + 1
    return np.concatenate(pts), np.concatenate(ids)


def test_k_of_the_typical_preset_is_recovered():
    optics = get_preset("typical").optics  # k1 = +0.002 (r / half diagonal), k2 = 0
    pts, ids = _lines(optics, 2)
    d = fit_paper_distortion(points_px=pts, line_ids=ids, width_px=1200, height_px=900)
    k_true = optics.k1 / HD ** 2  # eq. 3's k in px⁻² (docs/paper-notes.md: k_paper = k1 / half_diag² when k2 = 0)
    assert d.converged, d.message
    assert abs(d.k_per_px2 - k_true) <= 0.02 * k_true, \
        f"k {d.k_per_px2:.4e} px⁻² vs truth {k_true:.4e}; tolerance 2 %"
    assert abs(d.k1_half_diagonal - optics.k1) <= 4e-5, f"k1 {d.k1_half_diagonal:.6f} vs {optics.k1}, tol 4e-5"
    assert d.rms_after_px < 0.03 < d.rms_before_px * 0.5 + 0.03, \
        f"straightness rms {d.rms_before_px:.4f} → {d.rms_after_px:.4f} px (noise ≈ 0.024 px)"
    # a principal point ±0.3 px from the centre is weakly seen with 1.5 px of distortion at the corners
    pp = principal_point_px(optics=optics)
    assert np.hypot(d.u0_px - pp[0], d.v0_px - pp[1]) <= 3.0, "principal point within 3 px (weak here)"


def test_strong_distortion_pins_the_principal_point():
    optics = replace(get_preset("typical").optics, k1=-0.02, pp_offset_px=(6.0, -4.0))
    pts, ids = _lines(optics, 2)
    d = fit_paper_distortion(points_px=pts, line_ids=ids, width_px=1200, height_px=900)
    pp = principal_point_px(optics=optics)
    assert abs(d.k1_half_diagonal - optics.k1) <= 0.01 * abs(optics.k1), f"k1 {d.k1_half_diagonal:.5f}, tol 1 %"
    assert abs(d.u0_px - pp[0]) <= 0.5 and abs(d.v0_px - pp[1]) <= 0.5, \
        f"(u0, v0) = ({d.u0_px:.2f}, {d.v0_px:.2f}) vs ({pp[0]:.2f}, {pp[1]:.2f}); tolerance 0.5 px"
    assert d.u0_std_px < 0.5 and d.k_std_per_px2 > 0, "uncertainties are reported"


def test_variable_projection_reaches_the_minimum_of_literal_eq9():
    """Pinned decision: LM over (k, u0, v0) with (αᵢ, φᵢ) solved inside = LM over all of eq. 9's parameters."""
    optics = replace(get_preset("typical").optics, k1=-0.01)
    pts, ids = _lines(optics, 1)
    keep = np.arange(len(pts)) % 4 == 0  # a smaller literal problem
    pts, ids = pts[keep], ids[keep]
    ours = fit_paper_distortion(points_px=pts, line_ids=ids, width_px=1200, height_px=900)
    uniq, inv = np.unique(ids, return_inverse=True)
    c = np.array([599.5, 449.5])

    def eq9(p):  # p = (k·hd², u0 − cx, v0 − cy, α₁..αₙ, φ₁..φₙ)
        k, pp = p[0] / HD ** 2, c + p[1:3]
        a, f = p[3:3 + len(uniq)], p[3 + len(uniq):]
        d = pts - pp
        q = pts + k * d * np.sum(d * d, axis=1, keepdims=True)
        return q[:, 0] * np.cos(a[inv]) + q[:, 1] * np.sin(a[inv]) + f[inv]

    alpha0, phi0 = [], []
    for i in range(len(uniq)):  # each line's straight fit at k = 0: the normal is the least singular vector
        q = pts[inv == i]
        m = q.mean(axis=0)
        n = np.linalg.svd(q - m)[2][-1]
        alpha0.append(np.arctan2(n[1], n[0]))
        phi0.append(-n @ m)
    start = np.r_[0.0, 0.0, 0.0, alpha0, phi0]
    lit = least_squares(eq9, start, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert abs(lit.x[0] - ours.k1_half_diagonal) <= 1e-4 * abs(ours.k1_half_diagonal) + 1e-7, \
        f"literal eq. 9 k1 {lit.x[0]:.7f} vs ours {ours.k1_half_diagonal:.7f}"
    assert np.allclose(c + lit.x[1:3], (ours.u0_px, ours.v0_px), atol=0.01), "principal point agrees to 0.01 px"
    assert abs(np.sqrt(np.mean(lit.fun ** 2)) - ours.rms_after_px) <= 1e-6


def test_eq3_is_the_simulators_correction_model():
    """Pinned: our OpticsTruth's u = pp + (u_d − pp)(1 + k1 ρ²) is eq. 3 with k = k1 / half_diagonal²."""
    optics = replace(get_preset("typical").optics, k1=0.004, pp_offset_px=(2.0, -1.5))
    pp = principal_point_px(optics=optics)
    d = replace(_dummy(), k_per_px2=optics.k1 / HD ** 2, u0_px=float(pp[0]), v0_px=float(pp[1]))
    uv = np.random.default_rng(0).uniform((0, 0), (1199, 899), size=(500, 2))
    assert np.allclose(undistort_points(points_px=uv, distortion=d), undistort_px(uv_px=uv, optics=optics),
                       atol=1e-9)
    assert np.allclose(distort_points(points_px=undistort_points(points_px=uv, distortion=d), distortion=d), uv,
                       atol=1e-8), "distort ∘ undistort = identity"


def test_principal_point_convention_matches_table1():
    """Pinned: the paper counts from pixel corners; its (600.3, 450.2) is our (599.8, 449.7) = typical's pp."""
    pp = principal_point_px(optics=get_preset("typical").optics)
    assert np.allclose(pp + 0.5, (600.3, 450.2)), "Table 1's (u0, v0) is ours + 0.5 px"
    assert np.allclose(np.array([599.5, 449.5]) + 0.5, (600.0, 450.0)), "and its theoretical centre is ours + 0.5"
    d = replace(_dummy(), u0_px=599.8, v0_px=449.7, u0_corner_px=600.3, v0_corner_px=450.2)
    assert (d.u0_corner_px - d.u0_px, d.v0_corner_px - d.v0_px) == pytest.approx((0.5, 0.5))


def test_table1_k_cannot_be_in_px_minus_2():
    """Pinned: Table 1's k = 0.0122 "pixel⁻²" would move a corner pixel by k·r³ ≈ 5·10⁶ px; we report px⁻²
    in eq. 3's form (k_per_px2, ≈ 3.6·10⁻⁹ on `typical`) and k·(half diagonal)² beside it."""
    assert 0.0122 * HD ** 3 > 1e6
    assert get_preset("typical").optics.k1 / HD ** 2 == pytest.approx(3.556e-9, rel=1e-3)


def test_too_few_lines_is_a_value_error():
    with pytest.raises(ValueError, match="at least 2 lines"):
        fit_paper_distortion(points_px=np.random.default_rng(0).uniform(size=(20, 2)), line_ids=np.zeros(20),
                             width_px=1200, height_px=900)
    with pytest.raises(ValueError, match="line_ids"):
        fit_paper_distortion(points_px=np.zeros((20, 2)), line_ids=np.zeros(19), width_px=1200, height_px=900)


def _dummy() -> PaperDistortion:
    return PaperDistortion(0.0, 599.5, 449.5, 600.0, 450.0, 0.0, 0.0, 0.0, 0.0, np.zeros(0), np.zeros(0),
                           np.zeros(0), 0.0, 0.0, 0, 0, 1200, 900, True, "")
