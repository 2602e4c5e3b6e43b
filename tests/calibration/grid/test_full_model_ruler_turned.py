"""A ruler seen through a camera turned by about 90°: its image-vertical lines are ruler lines of constant y.

Frames rendered by the virtual rig (the `typical` preset turned by 90°, the ruler as the sample); the fit must
pair each image family with the ruler family it is, or every line point sits a random part of a pitch away and
the scale, squareness and rotation follow the wrong lines. Turned by 30°, beyond the line search, the ruler is
not used, and the set says so.
"""

from dataclasses import replace

import numpy as np
import pytest

from rigcal.calibration.grid.pipeline import calibrate_grid
from rigcal.devices.simulated.rig import build_virtual_rig
from rigcal.devices.simulated.truth import get_preset
from rigcal.sequences.capture import run_plan_step
from rigcal.sequences.plans import make_paper_plan


def _calibrate_turned(turn_deg: float):
    base = get_preset("typical")
    truth = replace(base, optics=replace(base.optics, theta_deg=base.optics.theta_deg + turn_deg), sample="ruler")
    rig = build_virtual_rig(truth=truth, seed=11)
    o = truth.optics
    plan = make_paper_plan(x0_um=0, y0_um=0, step_x_um=o.width_px * o.um_per_px / 2,
                           step_y_um=o.height_px * o.um_per_px / 2, moves_per_leg=3)
    frames = [f for k in range(len(plan.steps)) if (f := run_plan_step(plan=plan, step_index=k, frame_index=k,
                                                                       stage=rig.stage, camera=rig.camera))]
    cal = calibrate_grid(images=[f.image for f in frames], positions_um=np.array([[f.x_um, f.y_um] for f in frames]),
                         nominal_um_per_px=o.um_per_px * 1.01, ruler_pitch_um=rig.ruler_pitch_um, start_dir=(1, 1))
    return cal.full, truth


@pytest.fixture(scope="module")
def turned():
    return _calibrate_turned(90.0)


def test_the_ruler_lines_are_fitted_on_their_own_families(turned):
    full, _ = turned
    assert full.stats["scale_reference"] == "ruler" and full.stats["line_points"] > 1000
    assert full.stats["rms_line_um"] < 0.05  # µm; a line on the wrong family sits ~pitch/√12 = 14 µm off
    assert "ruler_not_used" not in {w["code"] for w in full.warnings}


def test_a_camera_near_90_degrees_is_no_degeneracy(turned):
    # There j11 and j22 are both s·cos θ and follow θ together (once a +0.999 `degenerate_parameters` warning on
    # every ruler rig near ±90°); judged as θ, µm/px and shear they are separate, and θ is within 0.01°.
    full, _ = turned
    assert "degenerate_parameters" not in {w["code"] for w in full.warnings}
    assert full.uncertainties["theta_deg"] < 0.01


def test_a_ruler_turned_beyond_the_line_search_is_not_used_and_says_so():
    # Lines are searched within ±12° of the image axes; at 30° none is found, and the scale comes from the
    # nominal µm/px (1 % off here) instead of the ruler: once silent.
    full, truth = _calibrate_turned(30.0)
    assert full.stats["line_points"] == 0 and full.stats["scale_reference"].startswith("nominal")
    warning = next(w for w in full.warnings if w["code"] == "ruler_not_used")
    assert warning["level"] == "warning" and warning["figures"]["ruler_pitch_um"] > 0
    turn = truth.optics.theta_deg % 90.0  # 24.4°: the preset's −5.6° plus 30°
    assert warning["figures"]["off_axis_deg"] == pytest.approx(min(turn, 90.0 - turn), abs=0.05)


def test_the_ruler_sets_the_scale_and_the_stage_its_errors(turned):
    full, truth = turned
    v, s = full.values, truth.stage
    # the nominal scale is 1 % off: only the ruler can bring µm/px within 100 ppm
    assert v["um_per_px_x"] == pytest.approx(truth.optics.um_per_px, rel=1e-4)
    assert v["um_per_px_y"] == pytest.approx(truth.optics.um_per_px, rel=1e-4)
    assert ((v["theta_deg"] - truth.optics.theta_deg + 180) % 360 - 180) == pytest.approx(0.0, abs=0.01)
    assert v["squareness_deg"] == pytest.approx(s.squareness_deg, abs=0.01)
    for name in ("scale_xp", "scale_xm", "scale_yp", "scale_ym"):
        assert v[name] == pytest.approx(getattr(s, name), abs=2e-4), name
