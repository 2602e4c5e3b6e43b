"""Statistics of single-shot (click-to-centre) residuals, per model."""

from dataclasses import dataclass

import numpy as np

from rigcal.calibration.errors import CalibrationInputError

WITHIN_UM = 0.2  # "within 0.2 µm" counts Euclidean residuals ≤ this (docs/conventions.md)


@dataclass(frozen=True)
class SingleShotStats:
    """Residual statistics (µm) of n located trials; `unmatched` trials whose feature was not found."""

    n: int
    unmatched: int
    max_um: float | None
    mean_um: float | None
    median_um: float | None
    within_0p2_share: float | None
    max_abs_dx_um: float | None
    max_abs_dy_um: float | None
    mean_abs_dx_um: float | None
    mean_abs_dy_um: float | None


def summarise_residuals(*, dx_um, dy_um) -> SingleShotStats:
    """Return the statistics of residuals (µm, one per trial; NaN = the feature was not found).

    The single-shot test of paper 000 (Hao et al. 2023, §5.2): click a point, move it to the image centre,
    measure the residual; the paper reports the share of 50 trials within 0.2 µm (Euclidean, as
    docs/conventions.md counts it).

    Parameters
    ----------
    dx_um, dy_um : (n,) array_like
        Residual per trial along x and y, µm, in the lab frame; NaN where the feature was not found.

    Returns
    -------
    SingleShotStats
        n located and unmatched trials; max, mean and median Euclidean residual (µm), the share within
        0.2 µm, and per axis the max and mean |residual| (µm); None for each figure when nothing was located.

    Raises
    ------
    CalibrationInputError
        dx_um and dy_um differ in length.
    """
    dx, dy = np.asarray(dx_um, dtype=float).ravel(), np.asarray(dy_um, dtype=float).ravel()
    if dx.shape != dy.shape:
        raise CalibrationInputError(f"dx_um and dy_um differ in length: {dx.shape} against {dy.shape}", field="dx_um")
    ok = np.isfinite(dx) & np.isfinite(dy)
    dx, dy, unmatched = dx[ok], dy[ok], int((~ok).sum())
    if not len(dx):
        return SingleShotStats(0, unmatched, *([None] * 8))
    e = np.hypot(dx, dy)
    ax, ay = np.abs(dx), np.abs(dy)
    return SingleShotStats(len(e), unmatched, float(e.max()), float(e.mean()), float(np.median(e)),
                           float(np.mean(e <= WITHIN_UM)), float(ax.max()), float(ay.max()), float(ax.mean()),
                           float(ay.mean()))
