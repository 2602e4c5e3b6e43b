"""ISO 230-2 evaluation of a bidirectional positioning test from its table of deviations.

Input: for each target position P_i (µm) and each run j, the deviation x_ij = measured − target (µm) of the
approach in the positive (↑) and the negative (↓) direction. Definitions (ISO 230-2:2014, as quoted in
docs/validation.md):

- x̄_i↑, x̄_i↓: mean deviation per target and direction; s_i↑, s_i↓: their standard deviations (n − 1);
- B_i = x̄_i↑ − x̄_i↓ (reversal value); B = max |B_i|; B̄ = mean B_i;
- R_i↑ = 4 s_i↑, R_i↓ = 4 s_i↓, R_i = max(2 s_i↑ + 2 s_i↓ + |B_i|, R_i↑, R_i↓); R↑, R↓, R = their maxima;
- E↑ = max x̄_i↑ − min x̄_i↑, E↓ likewise, E = max(x̄↑, x̄↓) − min(x̄↑, x̄↓) over both directions;
- M = max x̄_i − min x̄_i, x̄_i = (x̄_i↑ + x̄_i↓) / 2;
- A↑ = max(x̄_i↑ + 2 s_i↑) − min(x̄_i↑ − 2 s_i↑), A↓ likewise, A = the same over both directions.
"""

from dataclasses import dataclass

import numpy as np

from rigcal.calibration.errors import CalibrationInputError


@dataclass(frozen=True)
class TargetStats:
    """Per-target figures (µm) of an ISO 230-2 test."""

    target_um: float
    mean_up_um: float
    mean_down_um: float
    s_up_um: float
    s_down_um: float
    B_um: float
    R_up_um: float
    R_down_um: float
    R_um: float


@dataclass(frozen=True)
class Iso230Result:
    """Axis figures (µm) of an ISO 230-2 bidirectional test and the per-target table."""

    targets_um: tuple[float, ...]
    per_target: tuple[TargetStats, ...]
    A_um: float
    A_up_um: float
    A_down_um: float
    R_um: float
    R_up_um: float
    R_down_um: float
    B_um: float
    B_mean_um: float
    E_um: float
    E_up_um: float
    E_down_um: float
    M_um: float


def _as_table(values, name: str, shape: tuple[int, ...] | None) -> np.ndarray:
    table = np.asarray(values, dtype=float)
    if table.ndim != 2 or table.shape[1] < 2:
        raise CalibrationInputError(f"{name} must be (targets, runs) with at least 2 runs, got shape {table.shape}",
                                    field=name)
    if shape is not None and table.shape != shape:
        raise CalibrationInputError(f"{name} has shape {table.shape}, expected {shape}", field=name)
    if not np.all(np.isfinite(table)):
        raise CalibrationInputError(f"{name} holds non-finite deviations", field=name)
    return table


def _span(hi: np.ndarray, lo: np.ndarray) -> float:
    return float(np.max(hi) - np.min(lo))


def evaluate_iso230(*, targets_um, deviations_up_um, deviations_down_um) -> Iso230Result:
    """Return the ISO 230-2 figures of deviations (targets × runs, µm) measured in both directions.

    Implements ISO 230-2:2014's bidirectional evaluation (the definitions in the module docstring and
    docs/validation.md); neither paper defines it.

    Parameters
    ----------
    targets_um : (m,) array_like
        Target positions P_i, µm (m ≥ 2).
    deviations_up_um, deviations_down_um : (m, r) array_like
        Deviations x_ij = measured − target, µm, of run j at target i approached in + and in − (r ≥ 2 runs).

    Returns
    -------
    Iso230Result
        Per target x̄↑, x̄↓, s↑, s↓, B, R↑, R↓, R (µm); for the axis A, R, E (each also per direction), B, B̄
        and M (µm).

    Raises
    ------
    CalibrationInputError
        A table that is not (targets, ≥ 2 runs), tables of different shapes, non-finite deviations, or fewer
        than 2 targets or a target count that differs from the tables' rows.
    """
    targets = np.asarray(targets_um, dtype=float).ravel()
    up = _as_table(deviations_up_um, "deviations_up_um", None)
    down = _as_table(deviations_down_um, "deviations_down_um", up.shape)
    if len(targets) != up.shape[0] or len(targets) < 2:
        raise CalibrationInputError(f"{len(targets)} targets for a table of {up.shape[0]} rows; need ≥ 2 targets")
    m_up, m_dn = up.mean(axis=1), down.mean(axis=1)
    s_up, s_dn = up.std(axis=1, ddof=1), down.std(axis=1, ddof=1)
    b = m_up - m_dn
    r_up, r_dn = 4.0 * s_up, 4.0 * s_dn
    r = np.maximum.reduce([2.0 * s_up + 2.0 * s_dn + np.abs(b), r_up, r_dn])
    rows = tuple(TargetStats(*(float(v) for v in row)) for row in zip(targets, m_up, m_dn, s_up, s_dn, b, r_up, r_dn, r))
    both_hi = np.concatenate([m_up + 2.0 * s_up, m_dn + 2.0 * s_dn])
    both_lo = np.concatenate([m_up - 2.0 * s_up, m_dn - 2.0 * s_dn])
    means = np.concatenate([m_up, m_dn])
    return Iso230Result(
        targets_um=tuple(float(t) for t in targets), per_target=rows,
        A_um=_span(both_hi, both_lo), A_up_um=_span(m_up + 2.0 * s_up, m_up - 2.0 * s_up),
        A_down_um=_span(m_dn + 2.0 * s_dn, m_dn - 2.0 * s_dn),
        R_um=float(r.max()), R_up_um=float(r_up.max()), R_down_um=float(r_dn.max()),
        B_um=float(np.abs(b).max()), B_mean_um=float(b.mean()),
        E_um=_span(means, means), E_up_um=_span(m_up, m_up), E_down_um=_span(m_dn, m_dn),
        M_um=_span((m_up + m_dn) / 2.0, (m_up + m_dn) / 2.0))
