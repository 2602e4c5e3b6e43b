"""Warnings on synthetic captures with a known truth, each where it must fire and where it must not: a
backlash held at zero that matters for reversals, and without a ruler a lens that can carry the scale."""

from dataclasses import replace

import pytest

from rigcal.calibration.grid.full_model import compensation_warnings, fit_rig_model
from rigcal.devices.simulated.truth import get_preset
from rigcal.sequences.plans import make_paper_plan, make_reversal_plan
from tests.calibration.synthetic import make_synthetic_capture


def _stage(**stage):
    base = get_preset("typical")
    return replace(base, stage=replace(base.stage, **stage))


def _fit(truth, seed, **kw):
    data, J0, truth = make_synthetic_capture(preset="typical", truth=truth, seed=seed, points_per_pair=40, **kw)
    return fit_rig_model(data=data, J0=J0)


def _warning(model, code):
    return next((w for w in model.warnings if w["code"] == code), None)


# A stage whose moves walk 0.12 µm each (landing 0.03 µm): the paper plan's single reversal per axis cannot tell
# a 0.3 µm backlash from zero, so the set holds it at zero, and every reversal of that axis misses by it.
WALKING = {"repeat_sigma_um": 0.03, "walk_sigma_um": 0.12}


def test_a_real_backlash_held_at_zero_is_a_warning():
    model = _fit(_stage(backlash_x_um=0.3, backlash_y_um=0.3, **WALKING), seed=0)
    assert "backlash_x_um" in model.zeroed
    warning = _warning(model, "backlash_not_resolved")
    assert warning is not None and warning["level"] == "warning" and warning["figures"]["axis"] == "x"
    assert warning["figures"]["estimate_um"] > model.values["repeat_sigma_um"]
    assert warning["figures"]["estimate_um"] == pytest.approx(0.3, abs=2.5 * warning["figures"]["u_um"])


def test_a_backlash_held_at_zero_below_the_repeatability_is_not():
    # No backlash at all; the held estimates (0.09 µm on x) stay below the repeatability (0.12 µm).
    model = _fit(_stage(backlash_x_um=0.0, backlash_y_um=0.0, **WALKING), seed=5)
    assert {"backlash_x_um", "backlash_y_um"} <= set(model.zeroed)
    assert _warning(model, "backlash_not_resolved") is None


def test_the_reversal_plan_resolves_the_backlash_and_does_not_warn():
    plan = make_reversal_plan(x0_um=0, y0_um=0, step_x_um=300.0, step_y_um=225.0)
    model = _fit(_stage(backlash_x_um=0.3, backlash_y_um=0.3, **WALKING), seed=0, plan=plan)
    assert "backlash_x_um" not in model.zeroed
    assert model.values["backlash_x_um"] == pytest.approx(0.3, abs=3 * model.uncertainties["backlash_x_um"])
    assert _warning(model, "backlash_not_resolved") is None


def _overlap_plan(fraction_of_frame: float):
    o = get_preset("typical").optics
    return make_paper_plan(x0_um=0, y0_um=0, step_x_um=o.width_px * o.um_per_px * fraction_of_frame,
                           step_y_um=o.height_px * o.um_per_px * fraction_of_frame, moves_per_leg=10)


def test_without_a_ruler_a_small_overlap_lets_the_lens_carry_the_scale_and_says_so():
    # 12 % overlap: the correspondences lie in edge strips, where k1–k3 act as a magnification.
    model = _fit(get_preset("typical"), seed=0, plan=_overlap_plan(0.88), ruler=False)
    warning = _warning(model, "scale_lens_tradeoff")
    assert warning is not None and warning["level"] == "warning" and warning["figures"]["correlation"] > 0.95
    assert model.stats["scale_lens_correlation"] == warning["figures"]["correlation"]


def test_half_frame_overlaps_or_a_ruler_separate_scale_and_lens():
    for kw in ({"ruler": False}, {"ruler": True, "plan": _overlap_plan(0.88)}):
        model = _fit(get_preset("typical"), seed=0, **({"plan": _overlap_plan(0.5)} | kw))
        assert _warning(model, "scale_lens_tradeoff") is None, kw
    assert model.stats["scale_lens_correlation"] is None  # with a ruler J carries the scale, not the stage


def test_the_ruler_rotation_following_the_camera_is_no_degeneracy():
    # The reversal plan over the ruler: the ruler's rotation is the lines' angle minus the camera's, so it
    # correlates −0.999 with j21; θ itself is determined (u 0.0009°). Once a `degenerate_parameters` warning.
    plan = make_reversal_plan(x0_um=0, y0_um=0, step_x_um=300.0, step_y_um=225.0)
    model = _fit(get_preset("typical"), seed=0, plan=plan)
    assert _warning(model, "degenerate_parameters") is None
    assert model.values["theta_deg"] == pytest.approx(get_preset("typical").optics.theta_deg,
                                                      abs=3 * model.uncertainties["theta_deg"])
    assert model.uncertainties["theta_deg"] < 0.002


def test_a_reversing_move_on_an_unresolved_backlash_says_so():
    model = _fit(_stage(backlash_x_um=0.3, backlash_y_um=0.3, **WALKING), seed=0)
    back = compensation_warnings(model=model, travel_x=-50.0, travel_y=0.0, prev_dir_x=1, prev_dir_y=1)
    assert [w["code"] for w in back] == ["backlash_not_resolved"] and back[0]["parameters"] == ["backlash_x_um"]
    assert compensation_warnings(model=model, travel_x=50.0, travel_y=0.0, prev_dir_x=1, prev_dir_y=1) == []
