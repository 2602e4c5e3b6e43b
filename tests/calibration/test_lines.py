"""Ruler centre-line extraction against the renderer's truth (paper 000 §4.1A, first step)."""

from dataclasses import replace

import numpy as np
import pytest

from rigcal.calibration.lines import LinePoints, extract_line_points
from rigcal.devices.simulated.optics import project_sample_to_px, render_frame, unproject_px_to_sample
from rigcal.devices.simulated.ruler import RulerPattern
from rigcal.devices.simulated.truth import get_preset

RULER = RulerPattern(seed=1)
# The stage puts the sample point (−475, −475) µm at the image centre: the central block's label cells,
# with their 7-segment numerals, are in view.
NUMERALS_STAGE_UM = np.array([475.0, 475.0])


def _errors_px(lp: LinePoints, stage_um: np.ndarray, optics) -> np.ndarray:
    """Return each point's distance (px) from the true centre line of its family, via the renderer's truth."""
    s = unproject_px_to_sample(uv_px=lp.points_px, stage_lab_um=stage_um, optics=optics)
    across = np.where(lp.family == 0, s[:, 0], s[:, 1])
    return (across - np.round(across / RULER.pitch_um) * RULER.pitch_um) / optics.um_per_px


def _render(optics, stage_um, noisy: bool) -> np.ndarray:
    return render_frame(optics=optics, stage_lab_um=stage_um, ruler=RULER,
                        rng=np.random.default_rng(5) if noisy else None)


@pytest.mark.parametrize("theta_deg", [-10.0, -5.578, 0.0, 10.0])
def test_noise_free_points_lie_on_the_true_centre_lines(theta_deg):
    optics = replace(get_preset("typical").optics, theta_deg=theta_deg)
    stage = np.array([13.7, -21.3])
    lp = extract_line_points(image=_render(optics, stage, noisy=False), pitch_px=100.0)
    err = _errors_px(lp, stage, optics)
    rms, worst = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
    assert rms <= 0.01, f"θ={theta_deg}°: rms {rms:.4f} px, tolerance 0.01 px"
    assert worst <= 0.03, f"θ={theta_deg}°: worst point {worst:.4f} px off its line, tolerance 0.03 px"
    assert len(err) > 7000, f"θ={theta_deg}°: only {len(err)} points (step 2 px over ~22 lines)"


@pytest.mark.parametrize("theta_deg", [-10.0, -5.578, 10.0])
def test_every_visible_line_is_found_and_numbered_consecutively(theta_deg):
    optics = replace(get_preset("typical").optics, theta_deg=theta_deg)
    stage = np.array([13.7, -21.3])
    lp = extract_line_points(image=_render(optics, stage, noisy=False), pitch_px=100.0)
    s = unproject_px_to_sample(uv_px=lp.points_px, stage_lab_um=stage, optics=optics)
    for fam, axis in ((0, 0), (1, 1)):
        sel = lp.family == fam
        k = np.round(s[sel, axis] / RULER.pitch_um).astype(int)
        # every point of a line_index belongs to one ruler line, and grid_index is that line's rank
        for li in np.unique(lp.line_index[sel]):
            assert len(np.unique(k[lp.line_index[sel] == li])) == 1, f"line {li} mixes ruler lines"
        assert len(np.unique(k - lp.grid_index[sel])) == 1, "grid_index must count ruler pitches"
        # ruler lines whose middle crossing is ≥ 25 px inside the frame must all be found
        lines_um = np.arange(-30, 31) * RULER.pitch_um
        if fam == 0:
            pts = np.stack([lines_um, np.full_like(lines_um, -stage[1])], axis=1)
        else:
            pts = np.stack([np.full_like(lines_um, -stage[0]), lines_um], axis=1)
        uv = project_sample_to_px(sample_um=pts, stage_lab_um=stage, optics=optics)
        inside = (uv[:, fam] > 25) & (uv[:, fam] < (1200, 900)[fam] - 26)
        expected = set(np.round(lines_um[inside] / RULER.pitch_um).astype(int))
        assert expected <= set(k.tolist()), f"family {fam}: missed lines {sorted(expected - set(k))}"


def test_noisy_frame_with_marks_and_numerals_has_no_gross_outliers():
    optics = get_preset("typical").optics  # the simulator's default noise, blur and vignetting
    lp = extract_line_points(image=_render(optics, NUMERALS_STAGE_UM, noisy=True), pitch_px=100.0)
    err = _errors_px(lp, NUMERALS_STAGE_UM, optics)
    rms, worst = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
    assert rms <= 0.035, f"rms {rms:.4f} px with sensor noise, tolerance 0.035 px"
    # a point on a mark or numeral would be ≥ 10 µm = 20 px from any line
    assert worst <= 0.2, f"worst point {worst:.3f} px off its line, tolerance 0.2 px (no mark picked)"


@pytest.mark.parametrize("preset", ["backlash", "distorted"])
def test_other_scales_flip_and_strong_distortion(preset):
    optics = get_preset(preset).optics
    stage = np.array([-212.0, 133.0])
    lp = extract_line_points(image=_render(optics, stage, noisy=False), pitch_px=50.0 / optics.um_per_px)
    err = _errors_px(lp, stage, optics)
    worst = float(np.max(np.abs(err)))
    assert worst <= 0.03, f"{preset}: worst point {worst:.4f} px, tolerance 0.03 px"


def test_harsher_imaging_stays_sub_tenth_pixel():
    optics = replace(get_preset("typical").optics, vignetting=0.3, blur_sigma_px=2.0)
    stage = np.array([-512.3, 777.1])
    lp = extract_line_points(image=_render(optics, stage, noisy=True), pitch_px=115.0)  # nominal 15 % off
    err = _errors_px(lp, stage, optics)
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms <= 0.06, f"rms {rms:.4f} px with vignetting 0.3, blur σ 2 px, pitch 15 % off; tolerance 0.06 px"
    assert float(np.max(np.abs(err))) <= 0.3, "no gross outliers (tolerance 0.3 px)"


def test_output_contract():
    optics = get_preset("typical").optics
    lp = extract_line_points(image=_render(optics, np.zeros(2), noisy=False), pitch_px=100.0, step_px=4)
    n = len(lp.points_px)
    assert lp.points_px.shape == (n, 2) and lp.points_px.dtype == np.float64
    assert lp.family.shape == (n,) and lp.family.dtype == np.int8 and set(np.unique(lp.family)) == {0, 1}
    assert lp.line_index.shape == (n,) and lp.grid_index.shape == (n,)
    # family 0 lines run along v: their points spread in v, not in u
    for li in np.unique(lp.line_index[lp.family == 0]):
        pts = lp.points_px[lp.line_index == li]
        assert np.ptp(pts[:, 1]) > 5 * np.ptp(pts[:, 0])
    assert 5.0 <= lp.line_width_px <= 8.0, f"estimated line width {lp.line_width_px} px (3 µm at 0.5 µm/px = 6 px)"
    with pytest.raises(AttributeError):
        lp.family = None


@pytest.mark.parametrize("image, pitch, match", [
    (np.full((900, 1200), 128, np.uint8), 100.0, "ruler lines"),
    (np.random.default_rng(0).integers(0, 255, (900, 1200)).astype(np.uint8), 100.0, "ruler lines"),
    (np.zeros((900, 1200, 2)), 100.0, "2-D"),
    (np.zeros((900, 1200), np.uint8), 5.0, "pitch_px"),
])
def test_bad_input_raises_value_error(image, pitch, match):
    with pytest.raises(ValueError, match=match):
        extract_line_points(image=image, pitch_px=pitch)
