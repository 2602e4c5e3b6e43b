"""Paper 000 eq. 1, 2, 10 (homography from points and lines) and eq. 5, 6, 16 (decomposition, Table 1)."""

import numpy as np
import pytest

from rigcal.calibration.grid.homography import (
    compute_magnification,
    compute_paper_delta,
    decompose_homography,
    estimate_homography,
    fit_ruler_homography,
)
from rigcal.calibration.grid.paper.distortion import fit_paper_distortion, undistort_points
from rigcal.calibration.lines import extract_line_points
from rigcal.devices.simulated.optics import distort_px, render_frame, unproject_px_to_sample
from rigcal.devices.simulated.ruler import RulerPattern
from rigcal.devices.simulated.truth import get_preset

H_TRUE = np.array([[1.98, 0.21, 604.0], [-0.19, 2.01, 447.0], [2e-6, -1e-6, 1.0]])
TABLE1_R = np.array([[0.999, -0.045, 0.021], [0.02, 1.000, 0.013], [-0.014, -0.05, 0.999]])
TABLE1_T = np.array([-2.5, -2.7, 0.2])


def _apply(h, xy):
    p = np.c_[xy, np.ones(len(xy))] @ h.T
    return p[:, :2] / p[:, 2:3]


def _grid():
    g = np.arange(-5, 6) * 50.0
    world_pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    world_lines = np.r_[[[1.0, 0.0, -x] for x in g], [[0.0, 1.0, -y] for y in g]]
    return world_pts, world_lines


def test_dlt_recovers_h_from_points_lines_or_both():
    world_pts, world_lines = _grid()
    img_pts = _apply(H_TRUE, world_pts)
    img_lines = world_lines @ np.linalg.inv(H_TRUE)  # l = H⁻ᵀ L, as row vectors
    for kw in ({"world_points_um": world_pts, "image_points_px": img_pts},
               {"world_lines": world_lines, "image_lines": img_lines},
               {"world_points_um": world_pts, "image_points_px": img_pts, "world_lines": world_lines,
                    "image_lines": img_lines}):
        h = estimate_homography(**kw)
        assert np.allclose(h, H_TRUE, rtol=1e-8, atol=1e-10), f"H not recovered from {sorted(kw)}"


def test_line_mapping_is_inverse_transpose_not_eq2_as_printed():
    """Pinned: eq. 2 prints l = H⁻¹L; a line's points stay on it only with l = H⁻ᵀL (DLT: L × Hᵀl = 0)."""
    world_pts, _world_lines = _grid()
    on_line = world_pts[np.isclose(world_pts[:, 0], 100.0)]  # the ruler line X = 100
    line = np.array([1.0, 0.0, -100.0])
    img = np.c_[_apply(H_TRUE, on_line), np.ones(len(on_line))]
    right = np.linalg.inv(H_TRUE).T @ line
    printed = np.linalg.inv(H_TRUE) @ line
    assert np.allclose(img @ right / np.linalg.norm(right[:2]), 0.0, atol=1e-9)
    assert np.max(np.abs(img @ printed / np.linalg.norm(printed[:2]))) > 10.0, "eq. 2 as printed is not incident"
    # eq. 10's point form: p × (H P) = 0 holds; "P × H p" as printed does not
    P, p = np.r_[on_line[0], 1.0], img[0]
    assert np.allclose(np.cross(p, H_TRUE @ P) / np.linalg.norm(H_TRUE @ P), 0.0, atol=1e-9)
    assert np.linalg.norm(np.cross(P, H_TRUE @ p)) > 1.0


@pytest.fixture(scope="module", params=["typical", "backlash"])
def rendered(request):
    optics = get_preset(request.param).optics
    stage = np.array([13.3, -7.7])
    img = render_frame(optics=optics, stage_lab_um=stage, ruler=RulerPattern(seed=1),
                       rng=np.random.default_rng(2))
    lp = extract_line_points(image=img, pitch_px=50.0 / optics.um_per_px)
    dist = fit_paper_distortion(points_px=lp.points_px, line_ids=lp.line_index, width_px=1200, height_px=900)
    rh = fit_ruler_homography(points_px=undistort_points(points_px=lp.points_px, distortion=dist),
                              family=lp.family, line_index=lp.line_index, grid_index=lp.grid_index,
                              pitch_um=50.0, width_px=1200, height_px=900)
    return optics, stage, dist, rh


def test_ruler_homography_matches_the_simulator(rendered):
    optics, stage, dist, rh = rendered
    dec = decompose_homography(homography=rh.homography, u0_px=dist.u0_px, v0_px=dist.v0_px)
    f_true = 1.0 / optics.um_per_px
    assert abs(dec.fx_px_per_um / f_true - 1) <= 1e-4 and abs(dec.fy_px_per_um / f_true - 1) <= 1e-4, \
        f"fx, fy = {dec.fx_px_per_um:.6f}, {dec.fy_px_per_um:.6f} vs {f_true:.6f} px/µm; tolerance 1e-4 relative"
    assert abs(dec.rotation_deg - optics.theta_deg) <= 0.005, \
        f"ruler rotation {dec.rotation_deg:.5f}° vs θ {optics.theta_deg}°; tolerance 0.005°"
    assert abs(dec.shear) <= 1e-4 and rh.rms_point_px <= 0.01, f"shear {dec.shear:.2e}, rms {rh.rms_point_px:.4f}"
    # the ruler frame's origin and unit steps land on grid nodes, in the image's axis order
    nodes = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 50.0]])
    seen = distort_px(uv_px=_apply(rh.homography, nodes), optics=optics)
    s = unproject_px_to_sample(uv_px=seen, stage_lab_um=stage, optics=optics)
    assert np.allclose(s, np.round(s / 50.0) * 50.0, atol=0.01), f"H maps ruler nodes to nodes: {s}"
    step_x, step_y = s[1] - s[0], s[2] - s[0]
    assert np.allclose(step_x, (50.0, 0.0), atol=0.01)
    flip = -1.0 if optics.flip else 1.0  # the ruler Y is chosen along +v, so a mirrored camera sees −Y
    assert np.allclose(step_y, (0.0, 50.0 * flip), atol=0.01)
    assert np.linalg.norm(dec.translation_um[:2]) <= 50.0 * np.sqrt(0.5) + 1, "origin: the node nearest the centre"


def test_magnification_needs_the_optics_data(rendered):
    _, _, dist, rh = rendered
    bare = decompose_homography(homography=rh.homography, u0_px=dist.u0_px, v0_px=dist.v0_px)
    assert bare.magnification is None and bare.magnification_ratio is None
    half = decompose_homography(homography=rh.homography, u0_px=dist.u0_px, v0_px=dist.v0_px, camera_pixel_um=10.0)
    assert half.magnification is not None and half.magnification_ratio is None
    full = decompose_homography(homography=rh.homography, u0_px=dist.u0_px, v0_px=dist.v0_px,
                                camera_pixel_um=10.0, objective_magnification=20.0)
    expected = 10.0 * 0.5 * (full.fx_px_per_um + full.fy_px_per_um)
    assert full.magnification == pytest.approx(expected) and full.magnification_ratio == pytest.approx(expected / 20)


def test_table1_arithmetic():
    """Pinned: δ = rows 1–2 of R·t̂ with t̂ = t (Table 1's own numbers); M′ = M / 20; M = (fx + fy)/2 · L."""
    dx, dy = compute_paper_delta(rotation=TABLE1_R, translation_um=TABLE1_T)
    assert (round(dx, 4), round(dy, 4)) == (-2.3718, -2.7474), f"δ = ({dx:.5f}, {dy:.5f})"
    m, _ratio = compute_magnification(fx_px_per_um=0.993, fy_px_per_um=0.992, camera_pixel_um=20.0,
                                     objective_magnification=20.0)
    # fx, fy are printed to 3 decimals: M = 19.843 is (fx + fy)/2 · 20 within that rounding
    assert abs(m - 19.843) <= 20 * 0.0005 + 1e-9
    assert abs(19.843 / 20.0 - 0.9922) <= 5e-5 + 1e-12, "M′ = M / objective reproduces Table 1 (to its rounding)"


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="at least 4"):
        estimate_homography(world_points_um=np.zeros((3, 2)), image_points_px=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="3×3"):
        decompose_homography(homography=np.eye(2), u0_px=0.0, v0_px=0.0)
    with pytest.raises(ValueError, match="camera_pixel_um"):
        compute_magnification(fx_px_per_um=1.0, fy_px_per_um=1.0, camera_pixel_um=-1.0, objective_magnification=None)
