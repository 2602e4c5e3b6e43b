"""Forward and reverse correction tables per axis, as motion controllers take them: position, correction for
the positive direction, correction for the negative direction (docs/exports.md).

From the full model's per-axis stage errors (scale s± per direction, backlash b), with the axis zero as the
table's reference and the backlash split evenly about it (the API's "direction unknown" convention):
- forward: to arrive truly at P approaching in direction d, command P + c_d(P), c_d(P) = (P + d·b/2)/(1 + s_d) − P;
- reverse: a command C approached in direction d truly arrives at C + r_d(C), r_d(C) = C·s_d − d·b/2.
Squareness couples the axes and cannot be written into per-axis tables; the header states it.
"""

import csv
import io

import numpy as np

from rigcal.errors import ValidationError

MAX_ROWS_PER_AXIS = 10001


def axis_positions(*, min_um: float, max_um: float, spacing_um: float) -> np.ndarray:
    """Return the table positions: multiples of the spacing within [min, max], both ends included.

    Raises ValidationError naming the field: a spacing that is not positive or gives too many rows, an empty range.
    """
    if not spacing_um > 0:
        raise ValidationError("spacing_um must be > 0", field="spacing_um")
    if not max_um > min_um:
        raise ValidationError(f"the range [{min_um}, {max_um}] µm is empty", field="min_um")
    first, last = np.ceil(min_um / spacing_um), np.floor(max_um / spacing_um)
    if last - first + 1 > MAX_ROWS_PER_AXIS:
        raise ValidationError(f"{int(last - first + 1)} rows per axis at {spacing_um} µm; at most "
                              f"{MAX_ROWS_PER_AXIS}", field="spacing_um")
    inner = np.arange(first, last + 1) * spacing_um
    return np.unique(np.concatenate([[min_um], inner, [max_um]]))


def forward_correction(*, positions_um: np.ndarray, scale_p: float, scale_m: float, backlash_um: float) -> tuple:
    """Return (c+, c−): what to add to a target to arrive truly there approaching from below / from above."""
    plus = (positions_um + backlash_um / 2.0) / (1.0 + scale_p) - positions_um
    minus = (positions_um - backlash_um / 2.0) / (1.0 + scale_m) - positions_um
    return plus, minus


def reverse_correction(*, positions_um: np.ndarray, scale_p: float, scale_m: float, backlash_um: float) -> tuple:
    """Return (r+, r−): the true position minus the command, approaching from below / from above."""
    return positions_um * scale_p - backlash_um / 2.0, positions_um * scale_m + backlash_um / 2.0


def format_tables(*, stage: dict, ranges_um: dict, spacing_um: float, header: list[str]) -> str:
    """Return both tables for both axes as one CSV (comment lines first)."""
    out = io.StringIO()
    for line in header + [f"squareness (not in these per-axis tables): {stage.get('squareness_rad', 0.0)!r} rad",
                          "columns: table, axis, position_um, correction_positive_um, correction_negative_um"]:
        out.write(f"# {line}\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["table", "axis", "position_um", "correction_positive_um", "correction_negative_um"])
    for table, fn in (("forward", forward_correction), ("reverse", reverse_correction)):
        for axis in ("x", "y"):
            lo, hi = ranges_um[axis]
            pos = axis_positions(min_um=lo, max_um=hi, spacing_um=spacing_um)
            plus, minus = fn(positions_um=pos, scale_p=stage.get(f"scale_{axis}p", 0.0),
                             scale_m=stage.get(f"scale_{axis}m", 0.0), backlash_um=stage.get(f"backlash_{axis}_um", 0.0))
            for p, cp, cm in zip(pos, plus, minus):
                writer.writerow([table, axis, repr(float(p)), repr(float(cp)), repr(float(cm))])
    return out.getvalue()


def parse_tables(*, text: str) -> dict:
    """Return {(table, axis): array (n, 3)} read back from the CSV (comment lines skipped)."""
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    out: dict = {}
    for row in rows:
        out.setdefault((row["table"], row["axis"]), []).append(
            [float(row["position_um"]), float(row["correction_positive_um"]), float(row["correction_negative_um"])])
    return {k: np.array(v) for k, v in out.items()}
