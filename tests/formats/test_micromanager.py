"""The Micro-Manager block against a hand-computed case: parsed back, its affine applied to a pixel offset."""

import math

import numpy as np
import pytest

from rigcal.formats.errors import FormatError
from rigcal.formats.micromanager import format_block, parse_block, pixel_affine, pixel_size_um

NO_STAGE_ERRORS = {"scale_xp": 0.0, "scale_xm": 0.0, "scale_yp": 0.0, "scale_ym": 0.0, "squareness_rad": 0.0}


def _apply(affine, du, dv):
    a = affine
    return a[0] * du + a[1] * dv + a[2], a[3] * du + a[4] * dv + a[5]


def test_a_camera_turned_by_90_degrees_by_hand():
    # J = 2 px/µm · R(90°) = [[0, −2], [2, 0]]: a lab +X move shows as +v (down), +Y as −u.
    # A point seen (10, 4) px from the centre sits at J⁻¹·(10, 4) = (2, −5) µm; the stage that carries the
    # sample must move by (−2, +5) µm to centre it. So the affine is [[0, −0.5], [0.5, 0]] (MMCore order).
    affine = pixel_affine(j_px_per_um=[0.0, -2.0, 2.0, 0.0], stage=NO_STAGE_ERRORS, binning=1)
    assert affine == pytest.approx([0.0, -0.5, 0.0, 0.5, 0.0, 0.0])
    text = format_block(preset="Res20x", affine=affine, objective="20x", header=["hand case"])
    back = parse_block(text=text)["Res20x"]
    assert back["affine"] == affine and back["pixel_size_um"] == pytest.approx(0.5)
    assert _apply(back["affine"], 10.0, 4.0) == pytest.approx((-2.0, 5.0))
    assert "ConfigPixelSize,Res20x,Objective,Label,20x" in text


def test_stage_scale_and_binning_by_hand():
    # +1 % long on x in both directions: the command is the lab move / 1.01. Binning 2: values at binning 1
    # are half (Micro-Manager multiplies by the current binning).
    stage = NO_STAGE_ERRORS | {"scale_xp": 0.01, "scale_xm": 0.01}
    affine = pixel_affine(j_px_per_um=[2.0, 0.0, 0.0, 2.0], stage=stage, binning=2)
    assert affine == pytest.approx([-0.25 / 1.01, 0.0, 0.0, 0.0, -0.25, 0.0])
    assert pixel_size_um(affine=affine) == pytest.approx(math.sqrt(0.25 / 1.01 * 0.25))


def test_squareness_by_hand():
    # γ: a +y command truly moves (−sin γ, cos γ); to move truly along lab Y by 1 the command is
    # (tan γ, 1/cos γ). J = identity (1 px/µm): a point 1 px below the centre needs a lab move (0, −1).
    g = math.radians(0.5)
    affine = pixel_affine(j_px_per_um=[1.0, 0.0, 0.0, 1.0], stage=NO_STAGE_ERRORS | {"squareness_rad": g}, binning=1)
    assert _apply(affine, 0.0, 1.0) == pytest.approx((-math.tan(g), -1.0 / math.cos(g)))


def test_a_short_affine_line_is_named():
    with pytest.raises(FormatError, match="line 2: PixelSizeAffine needs 6 numbers") as info:
        parse_block(text="# x\nPixelSizeAffine,R,1,0,0\n")
    assert (info.value.line, info.value.field) == (2, "PixelSizeAffine")


def test_round_trip_of_random_maps():
    rng = np.random.default_rng(0)
    for _ in range(20):
        J = rng.normal(size=4)
        affine = pixel_affine(j_px_per_um=list(J), stage=NO_STAGE_ERRORS, binning=1)
        back = parse_block(text=format_block(preset="p", affine=affine, objective=None, header=[]))["p"]["affine"]
        assert back == affine  # repr() keeps every bit
        du, dv = rng.normal(size=2) * 100
        expected = -np.linalg.solve(J.reshape(2, 2), [du, dv])
        assert _apply(back, du, dv) == pytest.approx(tuple(expected))
