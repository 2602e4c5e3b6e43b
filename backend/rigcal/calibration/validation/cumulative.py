"""Statistics of the cumulative (closed-loop) test: per class, and the growth of the error with travel.

Class k is a closed square loop of k steps per side; its total travel is 4·k·side (µm). Each loop gives the
lab error (dx, dy) between its first and last frame. Per class and axis: the mean |error|, the standard
deviation of the signed error (n − 1) and n. The growth figure is the ordinary least-squares slope of the
class means of |error| against total travel, in µm per 1000 µm, with its standard uncertainty
u(b) = σ/√S (σ² = Σr²/(m − 2) over the m class means, S = Σ(T − T̄)²); with only two classes σ is
undefined and u(b) is propagated from the classes' standard errors of the mean, s_|e|/√n.
"""

from dataclasses import dataclass

import numpy as np

from rigcal.calibration.errors import CalibrationInputError

PER_UM = 1000.0  # the slope is reported per 1000 µm of travel


@dataclass(frozen=True)
class ClassStats:
    """One class of loops: its k, total travel (µm) and error statistics (µm); std is None below n = 2."""

    class_k: int
    travel_um: float
    mean_abs_dx_um: float
    mean_abs_dy_um: float
    std_dx_um: float | None
    std_dy_um: float | None
    n: int


@dataclass(frozen=True)
class CumulativeSummary:
    """The classes and, per axis, the slope of mean |error| against travel (µm per 1000 µm) with its u."""

    classes: tuple[ClassStats, ...]
    slope_x_um_per_1000um: float | None
    slope_y_um_per_1000um: float | None
    u_slope_x_um_per_1000um: float | None
    u_slope_y_um_per_1000um: float | None


def _std(values: np.ndarray) -> float | None:
    return float(values.std(ddof=1)) if len(values) > 1 else None


def fit_travel_slope(*, travel_um, mean_abs_um, sem_um) -> tuple[float | None, float | None]:
    """Return the OLS slope (µm per µm) of class means against travel and its standard uncertainty."""
    t, m, sem = (np.asarray(a, dtype=float) for a in (travel_um, mean_abs_um, sem_um))
    if len(np.unique(t)) < 2:
        return None, None
    dt = t - t.mean()
    s = float(dt @ dt)
    slope = float(dt @ (m - m.mean()) / s)
    if len(t) > 2:
        resid = m - m.mean() - slope * dt
        return slope, float(np.sqrt(resid @ resid / (len(t) - 2) / s))
    if not np.all(np.isfinite(sem)):
        return slope, None
    return slope, float(np.sqrt(np.sum((dt / s) ** 2 * sem ** 2)))


def _scaled(value: float | None) -> float | None:
    return None if value is None else value * PER_UM


def summarise_cumulative(*, class_k, travel_um, error_dx_um, error_dy_um) -> CumulativeSummary:
    """Return per-class statistics and the slopes from one row per loop (class k, travel, error dx, dy).

    The cumulative test of paper 000 (Hao et al. 2023, §5.3, Table 4's classes: closed square loops of k steps per
    side); the slope of the mean |error| against travel and its u(b) are ours (module docstring).

    Parameters
    ----------
    class_k : (n,) array_like of int
        Class of each loop (steps per side).
    travel_um : (n,) array_like
        Total travel of each loop, µm (4·k·side).
    error_dx_um, error_dy_um : (n,) array_like
        Lab error between each loop's first and last frame, µm.

    Returns
    -------
    CumulativeSummary
        Per class its travel (µm), mean |error| and standard deviation per axis (µm) and n; per axis the
        slope (µm per 1000 µm of travel) and its standard uncertainty (None where undefined).

    Raises
    ------
    CalibrationInputError
        The four inputs differ in length or are empty.
    """
    k, t = np.asarray(class_k, dtype=int), np.asarray(travel_um, dtype=float)
    ex, ey = np.asarray(error_dx_um, dtype=float), np.asarray(error_dy_um, dtype=float)
    if not (len(k) == len(t) == len(ex) == len(ey)) or len(k) == 0:
        raise CalibrationInputError("class_k, travel_um, error_dx_um and error_dy_um need one entry per loop, at "
                                    "least one", field="class_k")
    rows, sems = [], []
    for cls in np.unique(k):
        sel = k == cls
        ax, ay = np.abs(ex[sel]), np.abs(ey[sel])
        n = int(sel.sum())
        rows.append(ClassStats(int(cls), float(t[sel][0]), float(ax.mean()), float(ay.mean()), _std(ex[sel]),
                               _std(ey[sel]), n))
        sems.append([(_std(a) or np.nan) / np.sqrt(n) for a in (ax, ay)])
    sem_um = np.array(sems)
    travel = [r.travel_um for r in rows]
    bx, ux = fit_travel_slope(travel_um=travel, mean_abs_um=[r.mean_abs_dx_um for r in rows], sem_um=sem_um[:, 0])
    by, uy = fit_travel_slope(travel_um=travel, mean_abs_um=[r.mean_abs_dy_um for r in rows], sem_um=sem_um[:, 1])
    return CumulativeSummary(tuple(rows), _scaled(bx), _scaled(by), _scaled(ux), _scaled(uy))
