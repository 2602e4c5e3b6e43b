"""Correction tables against a hand-computed case, and forward ∘ reverse = identity."""

import pytest

from rigcal.errors import ValidationError
from rigcal.formats.correction_tables import axis_positions, format_tables, parse_tables

STAGE = {"scale_xp": 0.001, "scale_xm": -0.002, "scale_yp": 0.0, "scale_ym": 0.0005, "backlash_x_um": 2.0,
         "backlash_y_um": 0.0, "squareness_rad": 1e-4}


def _tables(spacing=250.0):
    text = format_tables(stage=STAGE, ranges_um={"x": (-1000.0, 1000.0), "y": (0.0, 900.0)}, spacing_um=spacing,
                         header=["test"])
    return text, parse_tables(text=text)


def test_hand_computed_rows():
    text, t = _tables()
    fx = {row[0]: row[1:] for row in t[("forward", "x")]}
    # arrive at 1000 from below: command (1000 + 1)/1.001 = 1000 exactly → correction 0; from above:
    # (1000 − 1)/0.998 = 1001.002004… → +1.002004…
    assert fx[1000.0] == pytest.approx([0.0, 999 / 0.998 - 1000], abs=1e-9)
    rx = {row[0]: row[1:] for row in t[("reverse", "x")]}
    assert rx[1000.0] == pytest.approx([0.0, -1.0], abs=1e-12)  # 1000·0.001 − 1 and 1000·(−0.002) + 1
    assert list(t[("forward", "y")][:, 0]) == [0.0, 250.0, 500.0, 750.0, 900.0]
    assert "squareness (not in these per-axis tables): 0.0001 rad" in text


def test_forward_then_reverse_is_the_identity():
    _, t = _tables(spacing=10.0)
    for axis, s_p, s_m, b in (("x", 0.001, -0.002, 2.0), ("y", 0.0, 0.0005, 0.0)):
        pos, c_p, c_m = t[("forward", axis)].T
        # the command for target P in direction d, then what that command truly does (the reverse map)
        for c, s, d in ((c_p, s_p, 1), (c_m, s_m, -1)):
            command = pos + c
            assert command + (command * s - d * b / 2) == pytest.approx(pos, abs=1e-9)


def test_bad_ranges_and_spacings():
    for kwargs, words, field in (({"min_um": 0, "max_um": 10, "spacing_um": 0}, "> 0", "spacing_um"),
                                 ({"min_um": 0, "max_um": 1e9, "spacing_um": 1}, "at most", "spacing_um"),
                                 ({"min_um": 5, "max_um": 5, "spacing_um": 1}, "is empty", "min_um")):
        with pytest.raises(ValidationError, match=words) as info:
            axis_positions(**kwargs)
        assert info.value.field == field
    assert list(axis_positions(min_um=-5, max_um=12, spacing_um=5)) == [-5, 0, 5, 10, 12]
