"""Ruler lines in the calibration frames: sub-pixel line points per frame (calibration/lines.py), thinned, and
the ruler family each image family is, through the coarse camera map."""

import numpy as np

from rigcal.calibration.lines import extract_line_points


def thin_line_points(points: np.ndarray, family: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Return every k-th line point so that at most max_points remain."""
    # Thousands of points per frame add little beyond a few hundred and dominate the fit's cost.
    stride = max(1, int(np.ceil(len(points) / max_points)))
    return points[::stride], family[::stride]


def frame_line_points(img: np.ndarray, pitch_px: float, max_line_points: int):
    """Return a frame's thinned ruler-line points (px) and image families, or None if it shows no lines."""
    try:
        lp = extract_line_points(image=img, pitch_px=pitch_px, step_px=6.0)
    except ValueError:
        return None  # no ruler lines in this frame
    return thin_line_points(lp.points_px, lp.family, max_line_points)


def ruler_families(image_family: np.ndarray, J0: np.ndarray) -> np.ndarray:
    """Return the ruler family (0: constant ruler x, 1: constant ruler y) of lines found per image family.

    Image family 0 runs along v, 1 along u (lines.py); the ruler lies within a few degrees of the stage axes
    (fit_setup.py), so through a camera turned by about 90° an image-vertical line is one of constant ruler y.
    """
    K = np.linalg.inv(J0)  # px → lab µm: the lab direction of an image direction
    along_lab_x = [abs(K[0, c]) > abs(K[1, c]) for c in (1, 0)]  # image family 0 runs along v, family 1 along u
    return np.where(np.asarray(image_family) == 0, int(along_lab_x[0]), int(along_lab_x[1]))
