"""Micro-Manager pixel-size configuration block (PixelSize_um and PixelSizeAffine) from a full model's camera map
and stage scales; conventions in docs/exports.md.

PixelSizeAffine is MMCore's six numbers a0..a5, row-major 2×3: a stage move (µm) = [[a0, a1], [a3, a4]]·(Δu, Δv)
+ (a2, a5) for a pixel offset (Δu, Δv) from the image centre (u right, v down): the move that brings the point
seen there to the centre. Micro-Manager keeps the values at binning 1 and scales them by the current binning.
"""

import math

import numpy as np

from rigcal.formats.errors import FormatError


def stage_command_matrix(*, scale_xp: float, scale_xm: float, scale_yp: float, scale_ym: float,
                         squareness_rad: float) -> np.ndarray:
    """Return the linear map lab displacement → stage command (mean of the two directions' scales; no backlash)."""
    sx = 1.0 + (scale_xp + scale_xm) / 2.0
    sy = 1.0 + (scale_yp + scale_ym) / 2.0
    # lab = [[1, −sin γ], [0, cos γ]]·(axis travels); travels = diag(sx, sy)·command
    lab_from_axes = np.array([[1.0, -math.sin(squareness_rad)], [0.0, math.cos(squareness_rad)]])
    return np.linalg.inv(lab_from_axes @ np.diag([sx, sy]))


def pixel_affine(*, j_px_per_um: list[float], stage: dict, binning: int) -> list[float]:
    """Return the six PixelSizeAffine numbers (µm per px at binning 1, no translation)."""
    J = np.asarray(j_px_per_um, dtype=float).reshape(2, 2)
    # A point seen Δp from the centre is centred by the lab move −J⁻¹·Δp; the stage command of that move.
    cmd = stage_command_matrix(scale_xp=stage.get("scale_xp", 0.0), scale_xm=stage.get("scale_xm", 0.0),
                               scale_yp=stage.get("scale_yp", 0.0), scale_ym=stage.get("scale_ym", 0.0),
                               squareness_rad=stage.get("squareness_rad", 0.0))
    A = cmd @ (-np.linalg.inv(J)) / float(binning)
    return [float(A[0, 0]), float(A[0, 1]), 0.0, float(A[1, 0]), float(A[1, 1]), 0.0]


def pixel_size_um(*, affine: list[float]) -> float:
    """Return the scalar pixel size: √|det| of the affine's linear part (µm per px)."""
    return math.sqrt(abs(affine[0] * affine[4] - affine[1] * affine[3]))


def format_block(*, preset: str, affine: list[float], objective: str | None, header: list[str]) -> str:
    """Return the configuration lines for one pixel-size preset, as Micro-Manager's .cfg file holds them."""
    lines = [f"# {line}" for line in header]
    if objective:
        lines.append("# Replace Objective,Label by the device and property that select this objective on your rig.")
        lines.append(f"ConfigPixelSize,{preset},Objective,Label,{objective}")
    lines.append(f"PixelSize_um,{preset},{pixel_size_um(affine=affine)!r}")
    lines.append(f"PixelSizeAffine,{preset}," + ",".join(repr(float(v)) for v in affine))
    return "\n".join(lines) + "\n"


def parse_block(*, text: str) -> dict:
    """Return {preset: {"pixel_size_um", "affine"}} read back from configuration lines (comments skipped)."""
    out: dict[str, dict] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split(",")
        if parts[0] == "PixelSize_um":
            out.setdefault(parts[1], {})["pixel_size_um"] = float(parts[2])
        elif parts[0] == "PixelSizeAffine":
            if len(parts) != 8:
                raise FormatError(f"line {number}: PixelSizeAffine needs 6 numbers, got {len(parts) - 2}", line=number,
                                  field="PixelSizeAffine")
            out.setdefault(parts[1], {})["affine"] = [float(v) for v in parts[2:]]
    return out
