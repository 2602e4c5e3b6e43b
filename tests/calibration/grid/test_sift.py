"""SIFT detection and pure-translation registration (paper 000 §4.1B) against the virtual rig's truth."""

from dataclasses import replace

import numpy as np
import pytest

from rigcal.calibration.grid.keypoint_registration import register_pair
from rigcal.calibration.grid.sift import FrameFeatures, detect_features
from rigcal.devices.simulated.optics import camera_matrix, undistort_px
from rigcal.devices.simulated.rig import build_virtual_rig


@pytest.fixture(scope="module")
def frames():
    """Frames of `typical`: a start, then after +300 µm X (exactly 6 ruler pitches), +225 µm Y, and far away."""
    rig = build_virtual_rig(preset="typical", seed=4)
    shots = []
    for dx, dy in ((0.0, 0.0), (300.0, 0.0), (0.0, 225.0), (2400.0, 1900.0)):
        rig.stage.move_rel(dx_um=dx, dy_um=dy)
        shots.append((rig.camera.snap().image, rig.stage.true_lab_um()))
    optics = rig.oracle.truth.optics
    feats = [detect_features(image=img, downscale=2) for img, _ in shots]
    ideal = [replace(f, keypoints_px=undistort_px(uv_px=f.keypoints_px, optics=optics).astype(np.float32))
             for f in feats]
    return shots, feats, ideal, camera_matrix(optics=optics)


def _truth(frames, a, b):
    shots, _, _, j = frames
    return j @ (shots[b][1] - shots[a][1])


@pytest.mark.parametrize("a, b", [(0, 1), (1, 2)])
def test_registration_of_undistorted_keypoints_is_accurate(frames, a, b):
    _, _, ideal, _ = frames
    reg = register_pair(features_a=ideal[a], features_b=ideal[b])
    err = np.array([reg.dx_px, reg.dy_px]) - _truth(frames, a, b)
    assert reg.ok, reg.reason
    assert np.all(np.abs(err) <= 0.05), f"shift error {err} px, tolerance 0.05 px per axis"
    assert reg.n_inliers >= 100 and reg.n_matches >= reg.n_inliers
    assert reg.points_a_px.shape == reg.points_b_px.shape == (reg.n_inliers, 2)
    resid = reg.points_b_px - reg.points_a_px - (reg.dx_px, reg.dy_px)
    assert np.all(np.hypot(*resid.T) <= 2.0), "inliers lie within ransac_px of the translation"


def test_sign_convention_is_content_displacement(frames):
    """dx = u_b − u_a: on `typical` (θ = −5.578°) a +X stage move carries the content right and up."""
    _, feats, _, _ = frames
    reg = register_pair(features_a=feats[0], features_b=feats[1])
    assert reg.ok and reg.dx_px > 550 and -70 < reg.dy_px < -45, (reg.dx_px, reg.dy_px)
    back = register_pair(features_a=feats[1], features_b=feats[0])
    assert back.dx_px == pytest.approx(-reg.dx_px, abs=0.05) and back.dy_px == pytest.approx(-reg.dy_px, abs=0.05)


def test_periodic_grid_does_not_alias_without_a_prior(frames):
    """The X step is exactly 6 pitches: the grid crossings alone would match at zero shift; the marks win."""
    _, feats, _, _ = frames
    reg = register_pair(features_a=feats[0], features_b=feats[1])
    assert reg.ok and abs(reg.dx_px - _truth(frames, 0, 1)[0]) < 1.0, f"{reg.dx_px} px, {reg.reason}"


def test_prior_and_gate_agree_and_the_gate_is_honoured(frames):
    _, feats, _, _ = frames
    free = register_pair(features_a=feats[1], features_b=feats[2])  # the +Y pair
    gated = register_pair(features_a=feats[1], features_b=feats[2], prior_shift_px=(0.0, 450.0), gate_px=80.0)
    tight = register_pair(features_a=feats[1], features_b=feats[2], prior_shift_px=(free.dx_px, free.dy_px),
                          gate_px=10.0)
    for reg in (gated, tight):
        assert reg.ok and np.hypot(reg.dx_px - free.dx_px, reg.dy_px - free.dy_px) < 0.02
    wrong = register_pair(features_a=feats[1], features_b=feats[2], prior_shift_px=(free.dx_px + 100.0, free.dy_px),
                          gate_px=30.0)  # one pitch off: the true shift lies outside the gate
    # Inside that gate the grid's crossings match one pitch away; that alias is refused, not returned as ok.
    assert not wrong.ok and wrong.reason.startswith("aliased"), (wrong.dx_px - free.dx_px, wrong.reason)
    assert np.isnan(wrong.dx_px) and wrong.n_inliers == 0


def test_frames_without_overlap_are_not_ok(frames):
    _, feats, _, _ = frames
    reg = register_pair(features_a=feats[0], features_b=feats[3])
    assert not reg.ok and reg.reason and np.isnan(reg.dx_px)


def test_features_contract_cap_mask_and_downscale(frames):
    shots, feats, _, _ = frames
    f = feats[0]
    assert isinstance(f, FrameFeatures) and f.keypoints_px.dtype == np.float32 and f.keypoints_px.shape[1] == 2
    assert f.descriptors.shape == (len(f.keypoints_px), 128) and (f.width_px, f.height_px) == (1200, 900)
    capped = detect_features(image=shots[0][0], max_features=200, downscale=2)
    assert len(capped.keypoints_px) <= 210, "the feature cap holds (OpenCV keeps ties)"
    mask = np.zeros((900, 1200), np.uint8)
    mask[:, 600:] = 1
    right = detect_features(image=shots[0][0], mask=mask, downscale=2)
    assert len(right.keypoints_px) > 0 and right.keypoints_px[:, 0].min() >= 590
    full = detect_features(image=shots[0][0], downscale=1)
    full_b = detect_features(image=shots[1][0], downscale=1)
    a = register_pair(features_a=full, features_b=full_b)
    b = register_pair(features_a=feats[0], features_b=feats[1])
    assert np.hypot(a.dx_px - b.dx_px, a.dy_px - b.dy_px) <= 0.05, "downscale 1 and 2 agree to 0.05 px"


def test_bad_input_raises_value_error(frames):
    _, feats, _, _ = frames
    with pytest.raises(ValueError, match="gate_px needs"):
        register_pair(features_a=feats[0], features_b=feats[1], gate_px=5.0)
    with pytest.raises(ValueError, match="ratio"):
        register_pair(features_a=feats[0], features_b=feats[1], ratio=1.5)
    with pytest.raises(ValueError, match="2-D"):
        detect_features(image=np.zeros((4, 4, 4, 4)))
