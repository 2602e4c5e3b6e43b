"""Paper 000's model (Tables 1–3, eq. 11–17) fitted on the virtual rig's 41-frame capture, and its compensation."""

import json
import math

import numpy as np
import pytest

from rigcal.calibration.grid.keypoint_registration import register_pair
from rigcal.calibration.grid.paper.compensation import paper_command_for_click, paper_command_for_displacement
from rigcal.calibration.grid.paper.model import PaperModel, fit_paper_model, model_to_dict
from rigcal.calibration.grid.paper.pairs import compute_quadrant_mu, compute_theta_deg
from rigcal.calibration.grid.sift import detect_features
from rigcal.devices.simulated.optics import camera_matrix, half_diagonal_px, unproject_px_to_lab, unproject_px_to_sample
from rigcal.devices.simulated.rig import build_virtual_rig
from rigcal.sequences.capture import run_plan_step
from rigcal.sequences.plans import make_paper_plan

# Paper 000, Table 2 (dy, dx in px; θ in degrees) and Table 3 (Δx+, Δx−, Δy+, Δy− in px), groups 1–10.
TABLE2 = [(-30, 304, -5.636), (-29, 306, -5.414), (-30, 308, -5.563), (-31, 308, -5.747), (-29, 303, -5.467),
          (-30, 307, -5.581), (-30, 306, -5.599), (-31, 308, -5.747), (-29, 305, -5.431), (-30, 306, -5.599)]
TABLE3 = [(-3, -4, -6, -4), (-7, -6, -6, -5), (-6, -8, -6, -5), (-5, -8, -5, -7), (-5, -6, -5, -6),
          (-4, -5, -7, -5), (-3, -7, -5, -4), (-6, -5, -6, -5), (-7, -4, -5, -6), (-6, -5, -6, -5)]


def _capture(preset: str, moves_per_leg: int = 10, seed: int = 1):
    """Run the paper's Fig. 10 plan (half-frame steps) on a seeded virtual rig; return frames and truth."""
    rig = build_virtual_rig(preset=preset, seed=seed)
    o = rig.oracle.truth.optics
    plan = make_paper_plan(x0_um=0.0, y0_um=0.0, step_x_um=o.width_px / 2 * o.um_per_px,
                           step_y_um=o.height_px / 2 * o.um_per_px, moves_per_leg=moves_per_leg)
    images, positions, true_lab = [], [], []
    for k in range(len(plan.steps)):
        frame = run_plan_step(plan=plan, step_index=k, frame_index=len(images), stage=rig.stage, camera=rig.camera)
        if frame is not None:
            images.append(frame.image)
            positions.append((frame.x_um, frame.y_um))
            true_lab.append(rig.stage.true_lab_um())
    return rig, images, np.array(positions), np.array(true_lab)


@pytest.fixture(scope="module")
def typical():
    rig, images, positions, true_lab = _capture("typical")
    features = [detect_features(image=img, downscale=2) for img in images]  # once per frame, as the full model
    model = fit_paper_model(images=images, positions_um=positions, nominal_um_per_px=rig.nominal_um_per_px,
                            ruler_pitch_um=50.0, features=features, camera_pixel_um=10.0,
                            objective_magnification=20.0)
    return rig, images, positions, true_lab, model, features


def test_table2_arithmetic():
    for dy, dx, theta in TABLE2:
        assert compute_theta_deg(dx_px=dx, dy_px=dy) == pytest.approx(theta, abs=5e-4), (dx, dy)
    # Table 2's average is the mean of its printed θ; from the unrounded θ it is −5.5786
    assert round(float(np.mean([t for _, _, t in TABLE2])), 3) == -5.578
    assert np.mean([compute_theta_deg(dx_px=dx, dy_px=dy) for dy, dx, _ in TABLE2]) == pytest.approx(-5.578, abs=1e-3)


def test_table3_means_and_eq18_use_delta_in_px_added_to_one():
    """Pinned: eq. 18's coefficients are 1 + Table 3's means in px (4.2 = −(1 − 5.2)) — dimensionally void,
    so we add the fraction Δ/commanded px instead; rows follow eq. 13's expanded form (its matrix misprints
    rows 2 and 3): Q1 (x+, y+), Q2 (x−, y+), Q3 (x−, y−), Q4 (x+, y−)."""
    xp, xm, yp, ym = np.mean(TABLE3, axis=0)
    assert (xp, xm, yp, ym) == pytest.approx((-5.2, -5.8, -5.7, -5.2))
    eq18 = [(4.2, 4.7), (4.8, 4.7), (4.8, 4.2), (4.2, 4.2)]  # μ = −[a cos β + b sin β] per quadrant
    for q, (a, b) in enumerate(eq18):
        beta = math.radians(30 + 90 * q)
        literal = compute_quadrant_mu(delta_xp=xp, delta_xm=xm, delta_yp=yp, delta_ym=ym, beta_rad=beta)
        assert literal == pytest.approx(-(a * math.cos(beta) + b * math.sin(beta)), abs=1e-9), f"eq. 18 row {q + 1}"


def test_eq17_literal_gain_and_eq19_numbers():
    """Pinned: eq. 17 read literally (M′·δx·μ·s·cos θ) would command +9.8× a +X move; eq. 19's 2.341 and 0.264
    are M′·δx·cos θ and |M′·δy·sin θ| of Table 1–2, the latter with the sign flipped (+0.265 from eq. 17)."""
    m_ratio, dx, dy, theta = 0.9922, -2.3718, -2.7474, math.radians(-5.578)
    gx, gy = m_ratio * dx * math.cos(theta), m_ratio * dy * math.sin(theta)
    assert gx == pytest.approx(-2.341, abs=2e-3) and gy == pytest.approx(0.265, abs=1e-3)
    mu_plus_x = -(4.2 * 1.0 + 4.7 * 0.0)  # eq. 18, β = 0
    assert gx * mu_plus_x == pytest.approx(9.84, abs=0.02), "literal gain: the stage would go ~10× too far"


def test_table1_on_the_simulator(typical):
    rig, _, _, _, m, _ = typical
    o = rig.oracle.truth.optics
    k_true = o.k1 / half_diagonal_px(optics=o) ** 2
    assert abs(m.k_per_px2 / k_true - 1) <= 0.02, f"k {m.k_per_px2:.4e} vs {k_true:.4e} px⁻², tolerance 2 %"
    assert abs(m.fx_px_per_um * o.um_per_px - 1) <= 1e-4 and abs(m.fy_px_per_um * o.um_per_px - 1) <= 1e-4
    pp = np.array([599.5, 449.5]) + o.pp_offset_px
    assert np.hypot(m.u0_px - pp[0], m.v0_px - pp[1]) <= 3.0, "principal point within 3 px (weak at this k)"
    assert (m.u0_corner_px - m.u0_px, m.v0_corner_px - m.v0_px) == pytest.approx((0.5, 0.5))
    assert m.magnification == pytest.approx(20.0, rel=1e-4) and m.magnification_ratio == pytest.approx(1.0, rel=1e-4)
    r = np.array(m.rotation)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and abs(m.ruler_rotation_deg - o.theta_deg) < 0.01
    assert (m.delta_x_um, m.delta_y_um) == pytest.approx(tuple((r @ np.array(m.translation_um))[:2]))


def test_given_registrations_are_undistorted_from_their_inliers(typical):
    """Registrations computed elsewhere (on distorted keypoints) give the same model: the fit re-estimates each
    shift from the eq. 3-corrected inliers."""
    rig, images, positions, _, m, features = typical
    regs = [register_pair(features_a=features[i], features_b=features[i + 1],
                          prior_shift_px=(positions[i + 1] - positions[i]) / rig.nominal_um_per_px, gate_px=150.0)
            for i in range(len(images) - 1)]
    again = fit_paper_model(images=images, positions_um=positions, nominal_um_per_px=rig.nominal_um_per_px,
                            ruler_pitch_um=50.0, registrations=regs)
    assert abs(again.theta_deg - m.theta_deg) <= 0.003
    assert abs(again.delta_xp_rel - m.delta_xp_rel) <= 2e-5 and abs(again.delta_ym_rel - m.delta_ym_rel) <= 2e-5
    raw = np.mean([r.dx_px for r in regs[:10]]) - np.mean([p.dx_px for p in m.pairs[:10]])
    assert abs(raw) > 0.2, f"distorted shifts differ by {raw:.3f} px: the correction matters"


def test_table2_dx_is_half_the_step_and_theta_is_scale_free():
    """Pinned: Table 2's dx ≈ 306 px is half of a 600 µm step at fx ≈ 0.993 px/µm (≈ 596 px), evidently from
    half-size images; θ is a ratio and does not care, and our shifts are always full-frame px."""
    assert 600 * 0.993 / 2 == pytest.approx(np.mean([dx for _, dx, _ in TABLE2]), rel=0.04)
    assert compute_theta_deg(dx_px=612, dy_px=-60) == pytest.approx(compute_theta_deg(dx_px=306, dy_px=-30))


def test_theta_from_x_pairs_is_the_camera_deflection(typical):
    rig, _, _, _, m, _ = typical
    o, st = rig.oracle.truth.optics, rig.oracle.truth.stage
    assert abs(m.theta_deg - o.theta_deg) <= 0.01, f"θ {m.theta_deg:.4f}° vs {o.theta_deg}°, tolerance 0.01°"
    xs = [p.theta_deg for p in m.pairs if p.axis == "x"]
    assert len(xs) == 20 and all(abs(t - o.theta_deg) < 0.05 for t in xs), "every X pair within 0.05°"
    # Y pairs see the Y travel, turned by the squareness error: reported apart, not averaged into θ
    assert abs(m.theta_y_deg - (o.theta_deg + st.squareness_deg)) <= 0.01, f"θ_y {m.theta_y_deg:.4f}°"
    assert m.flip is False


def test_deltas_follow_the_papers_definition(typical):
    rig, _, _positions, true_lab, m, _ = typical
    o, st = rig.oracle.truth.optics, rig.oracle.truth.stage
    j = camera_matrix(optics=o)
    t = math.radians(m.theta_deg)
    e = {"x": np.array([math.cos(t), math.sin(t)]), "y": np.array([-math.sin(t), math.cos(t)])}
    for p in m.pairs:  # eq. 12's term: measured along the travel (θ compensated) − commanded, in px
        d_true = j @ (true_lab[p.index_b] - true_lab[p.index_a])
        expected = p.direction * (e[p.axis] @ d_true) - abs(p.command_um) / o.um_per_px
        assert p.ok and abs(p.delta_px - expected) <= 0.06, f"pair {p.index_a}: {p.delta_px:.3f} vs {expected:.3f} px"
    # with no backlash, the relative Δ are the stage's per-direction scale errors
    for got, true in ((m.delta_xp_rel, st.scale_xp), (m.delta_xm_rel, st.scale_xm), (m.delta_yp_rel, st.scale_yp),
                      (m.delta_ym_rel, st.scale_ym)):
        assert abs(got - true) <= 1e-4, f"Δ_rel {got:.5f} vs scale error {true:.5f}, tolerance 1e-4"
    assert m.delta_xp_px == pytest.approx(m.delta_xp_rel * 600.0, rel=1e-3), "Δ in px of a 600 px step"
    assert m.mu_quadrants[1] == pytest.approx((1 + m.delta_xm_rel, 1 + m.delta_yp_rel))


def _click_trials(model: PaperModel | None, n: int = 50):
    """Return the lab residuals (µm) of n click-to-centre trials; model None is `none` (nominal, no rotation)."""
    rig = build_virtual_rig(preset="typical", seed=7)  # same seed for both models: paired noise draws
    o = rig.oracle.truth.optics
    rng = np.random.default_rng(11)
    centre = np.array([599.5, 449.5])
    centre_lab = unproject_px_to_lab(uv_px=centre, optics=o)
    out = []
    for _ in range(n):
        u, v = rng.uniform(40, 1160), rng.uniform(40, 860)
        sample = unproject_px_to_sample(uv_px=np.array([u, v]), stage_lab_um=rig.stage.true_lab_um(), optics=o)
        if model is None:
            cmd = ((centre[0] - u) * rig.nominal_um_per_px, (centre[1] - v) * rig.nominal_um_per_px)
        else:
            cmd = paper_command_for_click(model=model, u_px=u, v_px=v, width_px=1200, height_px=900)
        rig.stage.move_rel(dx_um=cmd[0], dy_um=cmd[1])
        out.append(sample + rig.stage.true_lab_um() - centre_lab)  # where the clicked point landed
    return np.array(out)


def test_click_to_centre_paper_beats_none(typical):
    m = typical[4]
    none = np.linalg.norm(_click_trials(None), axis=1)
    paper = np.linalg.norm(_click_trials(m), axis=1)
    summary = (f"none median {np.median(none):.3f} max {none.max():.3f} µm; paper median {np.median(paper):.3f} "
               f"max {paper.max():.3f} µm, within 0.2 µm {np.mean(paper <= 0.2):.0%}")
    assert np.median(none) > 5.0, summary
    assert np.median(paper) <= 0.12 and np.mean(paper <= 0.2) >= 0.9 and paper.max() <= 0.35, summary
    assert np.median(paper) * 50 < np.median(none), summary


def test_click_direction_turns_by_theta(typical):
    """Pinned: θ is the image-to-stage rotation of the move (eq. 16's s·cos θ, s·sin θ evidently mean the
    image vector turned by −θ), so commands rotate with the click and a +u click gives a command at 180° − θ."""
    m = typical[4]
    c = np.array([599.5, 449.5])
    right = paper_command_for_click(model=m, u_px=c[0] + 200, v_px=c[1], width_px=1200, height_px=900)
    down = paper_command_for_click(model=m, u_px=c[0], v_px=c[1] + 200, width_px=1200, height_px=900)
    turn = (math.degrees(math.atan2(right[1], right[0])) - (180.0 - m.theta_deg) + 180.0) % 360.0 - 180.0
    assert abs(turn) <= 0.02, f"command direction off 180° − θ by {turn:.4f}°"
    assert abs(np.dot(right, down)) / (np.linalg.norm(right) * np.linalg.norm(down)) < 1e-3
    assert paper_command_for_click(model=m, u_px=c[0], v_px=c[1], width_px=1200, height_px=900) == \
        pytest.approx((0.0, 0.0), abs=1e-9), "a click on the centre needs no move"


def test_compensated_displacement_beats_none(typical):
    m = typical[4]
    for dx, dy in ((1000.0, 0.0), (-1000.0, 0.0), (0.0, 1000.0), (0.0, -1000.0), (700.0, -700.0)):
        errs = {}
        for name in ("none", "paper"):
            rig = build_virtual_rig(preset="typical", seed=3, repeat_sigma_um=0.0)
            start = rig.stage.true_lab_um()
            cmd = (dx, dy) if name == "none" else paper_command_for_displacement(model=m, dx_um=dx, dy_um=dy)
            rig.stage.move_rel(dx_um=cmd[0], dy_um=cmd[1])
            errs[name] = float(np.linalg.norm(rig.stage.true_lab_um() - start - (dx, dy)))
        # the paper model has no squareness term: a Y move keeps 1000 µm · sin 0.03° ≈ 0.52 µm across
        limit = 0.6 if dy else 0.15
        assert errs["paper"] <= limit and errs["none"] >= 0.8, f"({dx}, {dy}): {errs}"


def test_mirrored_camera_is_detected_on_a_short_capture():
    rig, images, positions, _ = _capture("backlash", moves_per_leg=2)
    m = fit_paper_model(images=images, positions_um=positions, nominal_um_per_px=rig.nominal_um_per_px,
                        ruler_pitch_um=50.0)
    o, st = rig.oracle.truth.optics, rig.oracle.truth.stage
    assert m.flip is True and abs(m.theta_deg - o.theta_deg) <= 0.03, (m.flip, m.theta_deg)
    assert m.magnification is None and m.magnification_ratio is None, "no camera data: M and M′ are None"
    # the first +X pairs carry no backlash (the plan approaches from below): Δx+ is the scale error
    assert abs(m.delta_xp_rel - st.scale_xp) <= 2e-4, f"Δx+ {m.delta_xp_rel:.5f} vs {st.scale_xp}"


def test_model_to_dict_is_json_with_units_in_the_keys(typical):
    d = model_to_dict(typical[4])
    json.dumps(d, allow_nan=False)
    units = ("_px", "_um", "_deg", "_rad", "_rel", "_per_um", "_per_px", "_per_px2", "_half_diagonal")
    unitless = {"magnification", "magnification_ratio", "rotation_matrix", "flip", "mu_quadrants_q1_to_q4_x_y",
                "pairs", "homography_px_per_um"}
    for key, value in d.items():
        if isinstance(value, (int, float, list)) and not isinstance(value, bool):
            assert key.endswith(units) or key in unitless, f"{key} has no unit in its name"
    assert len(d["pairs"]) == 40 and {"theta_deg", "delta_px", "dx_px", "command_um"} <= set(d["pairs"][0])


def test_bad_input_raises_value_error(typical):
    _, images, positions, _, m, _ = typical
    with pytest.raises(ValueError, match="positions_um"):
        fit_paper_model(images=images[:3], positions_um=positions[:2], nominal_um_per_px=0.5, ruler_pitch_um=50.0)
    with pytest.raises(ValueError, match="registrations"):
        fit_paper_model(images=images[:3], positions_um=positions[:3], nominal_um_per_px=0.5, ruler_pitch_um=50.0,
                        registrations=[None])
    with pytest.raises(ValueError, match="600×450"):
        paper_command_for_click(model=m, u_px=1.0, v_px=1.0, width_px=600, height_px=450)
    with pytest.raises(ValueError, match="finite"):
        paper_command_for_displacement(model=m, dx_um=float("nan"), dy_um=0.0)
