"""The full model's lens models on synthetic captures with known fields (the virtual rig's, fields.py): the
cross-validated choice, the field and the click-to-centre mapping recovered, no distortion leaking into the
stage, and the principal point's prior and warnings."""

from dataclasses import replace

import numpy as np
import pytest

from rigcal.calibration.grid.full_model import fit_rig_model, lab_displacement_for_click
from rigcal.calibration.grid.lens import undistort_points
from rigcal.devices.simulated.fields import BrownConrady, GalvoScan, lscm_published_field
from rigcal.devices.simulated.optics import camera_matrix
from rigcal.devices.simulated.truth import get_preset
from tests.calibration.synthetic import make_synthetic_capture, true_correction_px, true_values

CENTRE = np.array([599.5, 449.5])
FIELD_TOL_RESONANT_PX = 0.25
GRID = np.stack(np.meshgrid(np.linspace(20, 1179, 30), np.linspace(20, 879, 24)), -1).reshape(-1, 2)


def _typical(**optics):
    truth = get_preset("typical")
    return replace(truth, optics=replace(truth.optics, **optics))


def _fit(truth, seed=11, **kw):
    data, J0, truth = make_synthetic_capture(preset="typical", truth=truth, seed=seed, points_per_pair=40,
                                             moves_per_leg=6, **kw)
    return fit_rig_model(data=data, J0=J0), truth


def _codes(model) -> set[str]:
    return {w["code"] for w in model.warnings}


def field_error_px(model, truth) -> float:
    """Return the largest error of the fitted correction over the frame after removing a best-fit affine map
    (an affine field is the camera map's, not the lens model's)."""
    d = (undistort_points(points_px=GRID, distortion=model.distortion) - GRID) - \
        true_correction_px(truth=truth, points_px=GRID)
    A = np.column_stack([np.ones(len(GRID)), GRID - CENTRE])
    return float(np.abs(d - A @ np.linalg.lstsq(A, d, rcond=None)[0]).max())


def click_error_um(model, truth) -> float:
    """Return the largest error over the frame of the lab move that centres a clicked pixel (µm)."""
    J = camera_matrix(optics=truth.optics)
    ideal = GRID + true_correction_px(truth=truth, points_px=GRID)
    centre_ideal = CENTRE + true_correction_px(truth=truth, points_px=CENTRE[None])[0]
    true_moves = np.linalg.solve(J, (centre_ideal - ideal).T).T
    fitted = np.array([lab_displacement_for_click(model=model, u_px=u, v_px=v) for u, v in GRID])
    return float(np.abs(fitted - true_moves).max())


def _stage_is_clean(model, truth):
    expected = true_values(truth)
    for name in ("scale_xp", "scale_xm", "scale_yp", "scale_ym"):
        assert abs(model.values[name] - expected[name]) < 6e-5, name
    assert abs(model.values["squareness_deg"] - expected["squareness_deg"]) < 0.005


def test_scan_distortion_chooses_the_polynomial_and_leaves_the_stage_alone():
    # The published confocal field (x²y, xy² dominated, ~2.6 px): radial models force it into k1, k2 and a far
    # principal point, whose linear part once showed up as −6 % stage scale errors on a perfect stage.
    truth = _typical(k1=0.0, pp_offset_px=(0.0, 0.0),
                     distortion=lscm_published_field(width_px=1200, height_px=900))
    model, truth = _fit(truth)
    sel = model.lens_selection
    assert sel["chosen"] == "polynomial" and model.distortion.kind == "polynomial"
    assert sel["cv_rms_px"]["polynomial"] < 0.1 * min(sel["cv_rms_px"]["radial"], sel["cv_rms_px"]["radial_tangential"])
    assert field_error_px(model, truth) < 0.03          # px; tracks are 0.015 px per axis
    assert click_error_um(model, truth) < 0.015         # µm at 0.5 µm/px
    _stage_is_clean(model, truth)
    assert "lens_model_chosen" in _codes(model) and "residual_high" not in _codes(model)


def test_a_resonant_scanner_is_held_by_the_polynomial_as_far_as_third_order_goes():
    # A sinusoidal fast axis (30 % of a half period) behind a tan-law galvo: 20 px at the edges, with terms
    # beyond third order that no model here holds; what is left is a few hundredths of a pixel.
    truth = _typical(k1=0.0, distortion=GalvoScan(resonant_fill=0.3))
    model, truth = _fit(truth)
    assert model.lens_selection["chosen"] == "polynomial"
    assert field_error_px(model, truth) < FIELD_TOL_RESONANT_PX
    assert click_error_um(model, truth) < FIELD_TOL_RESONANT_PX * 0.5
    radial_cv = model.lens_selection["cv_rms_px"]["radial"]
    assert model.lens_selection["cv_rms_px"]["polynomial"] < 0.25 * radial_cv


def test_tangential_distortion_is_recovered_about_the_centre():
    p1, p2 = 4e-4, -3e-4
    truth = _typical(distortion=BrownConrady(p1=p1, p2=p2))
    model, truth = _fit(truth)
    # A radial model with its centre moved ~190 px explains the same field to first order; the tangential one,
    # about the centre, is preferred when both score alike. The moved centre is a note on that choice (info),
    # not a warning: the model chosen has no principal point off the centre.
    assert model.lens_selection["chosen"] == "radial_tangential"
    far = next(w for w in model.warnings if w["code"] == "principal_point_far")
    assert far["level"] == "info" and far["figures"]["distance_from_centre_px"] > 100
    assert not [w for w in model.warnings if w["level"] == "warning"]
    assert field_error_px(model, truth) < 0.02
    # the correction form's p are the negatives of the forward field's, to first order
    assert model.distortion.value("p1") == pytest.approx(-p1, abs=3e-5)
    assert model.distortion.value("p2") == pytest.approx(-p2, abs=3e-5)
    _stage_is_clean(model, truth)


def test_a_principal_point_far_off_is_found_and_reported():
    truth = _typical(k1=-0.008, pp_offset_px=(150.0, -100.0))
    model, truth = _fit(truth)
    # The radial candidate finds the centre; radial_tangential about the image centre explains the same field to
    # first order and is chosen, so the far centre is a note on that choice, not a warning about the set.
    warning = next(w for w in model.warnings if w["code"] == "principal_point_far")
    assert model.lens_selection["chosen"] != "radial" and warning["level"] == "info"
    assert warning["figures"]["pp_u_px"] == pytest.approx(749.5, abs=1.0)
    assert warning["figures"]["pp_v_px"] == pytest.approx(349.5, abs=1.0)
    assert field_error_px(model, truth) < 0.02
    assert click_error_um(model, truth) < 0.01


def test_without_distortion_the_principal_point_is_fixed_with_its_reason():
    truth = _typical(k1=0.0, pp_offset_px=(0.0, 0.0))
    model, truth = _fit(truth)
    assert model.lens_selection["chosen"] == "radial"
    warning = next(w for w in model.warnings if w["code"] == "principal_point_fixed")
    assert "do not determine the principal point" in warning["message"]
    assert model.values["pp_u_px"] == 599.5 and model.values["pp_v_px"] == 449.5
    assert "pp_u_px" in model.fixed and abs(model.values["k1"]) < 1e-4


def test_a_residual_above_what_the_image_noise_predicts_is_a_warning():
    # the tracks are 4× noisier than the images are said to allow
    model, _ = _fit(get_preset("typical"), track_sigma_px=0.06, predicted_sigma_px=0.015)
    warning = next(w for w in model.warnings if w["code"] == "residual_high")
    assert warning["figures"]["ratio"] == pytest.approx(4.0, rel=0.15)
