"""Orthogonality of a three-axis stage from a laser sweep (paper 001 §3.2, Table 1, Figures 8–9).

A sweep is a set of rows: the axis that moved, the encoder position (x, y, z) and the readings (u, v, w) of
sensors A, B, C. Per axis, the sensor-space points are fitted by a line twice, with the paper's gross-error
filter and with the robust MSAC fit; the chosen `method` gives the angles, their uncertainties, the verdict,
the squareness, the straightness and the per-point σ, η. docs/orthogonality.md has the reasoning.
"""

import numpy as np

from rigcal.calibration.errors import CalibrationInputError
from rigcal.calibration.orthogonality.angles import (
    bootstrap_angles_deg,
    classify_orthogonality,
    compute_pair_angles,
    describe_squareness,
    summarise_bootstrap,
)
from rigcal.calibration.orthogonality.common import (
    AXES,
    PAIRS,
    check_count,
    check_float_array,
    check_positive,
    compute_cross,
)
from rigcal.calibration.orthogonality.line_fit import (
    MIN_FIT_POINTS,
    fit_line_paper,
    fit_line_robust,
    pool_sensor_sigma_um,
)
from rigcal.calibration.orthogonality.residuals import compute_sigma_eta, compute_straightness, describe_eta_reference
from rigcal.calibration.orthogonality.result import OrthogonalityResult

METHODS = ("robust", "paper")
MAX_BOOTSTRAP = 100_000
# A row of axis X may show y and z jitter by encoder noise, but not travel: more than 1 % of the moving axis's
# span on another axis means the sweep was not one axis at a time, and the fitted "line" would be a diagonal.
CROSS_TRAVEL_FRACTION = 0.01
PARALLEL_SIN = 1e-6
MAX_POOL_ROUNDS = 4


def _check_axis_labels(axis) -> np.ndarray:
    """Return the axis labels as an array of str after checking each is X, Y or Z."""
    labels = np.asarray(list(axis) if not isinstance(axis, str) else [axis], dtype=object)
    for n, label in enumerate(labels):
        if label not in AXES:
            raise CalibrationInputError(f"axis[{n}] = {label!r} is not X, Y or Z", field="axis")
    return labels.astype(str)


def _split_axes(*, labels, encoder_um, readings_um) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Return (rows, points, moving-axis encoder) per axis after checking the sweep moved one axis at a time."""
    out = []
    for name in AXES:
        count = int(np.sum(labels == name))
        if count < MIN_FIT_POINTS:
            raise CalibrationInputError(f"axis {name} has {count} point(s); a line fit needs at least {MIN_FIT_POINTS}",
                                        field="axis")
    for k, name in enumerate(AXES):
        rows = np.flatnonzero(labels == name)
        enc = encoder_um[rows]
        span = float(np.ptp(enc[:, k]))
        for j in range(3):
            if j != k and np.ptp(enc[:, j]) > CROSS_TRAVEL_FRACTION * span:
                raise CalibrationInputError(f"rows of axis {name} move the {'xyz'[j]} encoder by "
                                            f"{np.ptp(enc[:, j]):.3f} µm (over 1 % of the {span:.3f} µm {name} "
                                            "travel); "
                                            "a sweep moves one axis at a time", field="encoder_um")
        out.append((rows, readings_um[rows], enc[:, k]))
    return out


def _residual_vectors(*, per_axis, fits) -> list[np.ndarray]:
    """Return each axis's full residual vectors (perpendicular plus along the line against the encoder)."""
    out = []
    for (_, p, s), fit in zip(per_axis, fits):
        perp, along = fit.compute_residuals_um(points_um=p, encoder_um=s)
        out.append(perp + np.outer(along, fit.direction))
    return out


def _fit_robust(*, per_axis, seed: int) -> tuple[tuple, np.ndarray]:
    """Return the robust fits and σ̂ per sensor: per-axis MSAC, then re-cuts with each sensor's pooled σ̂."""
    fits = tuple(fit_line_robust(points_um=p, encoder_um=s, axis=AXES[k], rows=r, seed=seed)
                 for k, (r, p, s) in enumerate(per_axis))
    # The noise is the sensors': the same σ for u in the X, Y and Z sweeps. Pooled (75 values per sensor) it
    # gives a steadier cut than one axis alone, and a noisier sensor keeps its points. The first, isotropic cut
    # may have dropped some of that sensor's good points and pulled its lines towards the rest, so σ̂ and the
    # cut are iterated together (a fixed point within 1 % in two or three rounds).
    sigma = pool_sensor_sigma_um(residuals_um=_residual_vectors(per_axis=per_axis, fits=fits))
    for _ in range(MAX_POOL_ROUNDS):
        fits = tuple(fit_line_robust(points_um=p, encoder_um=s, axis=AXES[k], rows=r, sensor_sigma_um=sigma,
                                     initial_keep=fit.kept)
                     for k, ((r, p, s), fit) in enumerate(zip(per_axis, fits)))
        new = pool_sensor_sigma_um(residuals_um=_residual_vectors(per_axis=per_axis, fits=fits))
        done = np.all(np.abs(new - sigma) <= 0.01 * np.maximum(sigma, 1e-12))
        sigma = new
        if done:
            break
    return fits, sigma


def _pairs_of(fits) -> dict:
    """Return compute_pair_angles of three fits, refusing parallel lines."""
    directions = np.array([f.direction for f in fits])
    for key, i, j in PAIRS:
        if np.linalg.norm(compute_cross(a=directions[i], b=directions[j])) < PARALLEL_SIN:
            raise CalibrationInputError(f"the fitted {AXES[i]} and {AXES[j]} lines are parallel; the sensors cannot "
                                        "tell "
                                        "these axes apart", field="readings_um")
    return compute_pair_angles(directions=directions, covariances=np.array([f.direction_cov for f in fits]),
                               dofs=[f.dof for f in fits])


def _points(*, n_rows, labels, per_axis, fits, other) -> tuple:
    """Return, per sweep row, σ, η, the along-line residual and whether each method removed the point."""
    directions = np.array([f.direction for f in fits])
    out: list[dict | None] = [None] * n_rows
    straightness = {}
    for k, ((rows, pts, enc), fit, alt) in enumerate(zip(per_axis, fits, other)):
        perp, along = fit.compute_residuals_um(points_um=pts, encoder_um=enc)
        sigma, eta = compute_sigma_eta(perp_um=perp, directions=directions, axis_index=k)
        straightness[AXES[k]] = compute_straightness(perp_um=perp, kept=fit.kept, directions=directions,
                                                     axis_index=k)
        removed = {fit.method: ~fit.kept, alt.method: ~alt.kept}
        for n, row in enumerate(rows):
            out[int(row)] = {"axis": str(labels[row]), "index": int(row), "sigma_um": float(sigma[n]),
                             "eta_deg": float(eta[n]), "along_um": float(along[n]), "removed": bool(~fit.kept[n]),
                             "removed_paper": bool(removed["paper"][n]), "removed_robust": bool(removed["robust"][n])}
    return tuple(out), straightness


def analyze_sweep(*, axis, encoder_um, readings_um, threshold_deg: float = 0.1, gross_threshold_um: float = 20.0,
                  method: str = "robust", bootstrap: int = 0, seed: int = 0) -> OrthogonalityResult:
    """Fit each axis's line (paper filter and robust MSAC), then the angles, verdict, squareness and errors.

    Implements paper 001 (Wang et al. 2021): the spatial line fit of eq. 2 (total least squares, decision P3
    in docs/paper-notes.md) with §5's gross-error filter (P4), the angles α, β, γ between the fitted X, Y, Z
    lines of eq. 3 (α the X–Y angle, as the text says; P1) and the orthogonality rule of Table 1 with the
    threshold T_abc (P6). The robust MSAC fit beside it is ours.

    Parameters
    ----------
    axis : (n,) sequence of str
        The axis that moved for each row: "X", "Y" or "Z".
    encoder_um : (n, 3) array_like
        Stage encoder position (x, y, z) of each row, µm.
    readings_um : (n, 3) array_like
        Readings (u, v, w) of sensors A, B, C of each row, µm.
    threshold_deg : float, optional
        T_abc in degrees, in (0, 90).
    gross_threshold_um : float, optional
        The paper filter's distance from the line beyond which a point is removed, µm (§5: 0.02 mm).
    method : {"robust", "paper"}, optional
        Which fit the angles, verdict and points report; both are fitted and returned.
    bootstrap : int, optional
        Bootstrap resamples for the angles' confidence intervals (0: none).
    seed : int, optional
        Seed of the robust fit and the bootstrap.

    Returns
    -------
    OrthogonalityResult
        Per axis pair the angle and its standard uncertainty (°), the verdict, squareness, straightness (µm)
        per axis, per point σ (µm) and η (°) and whether it was removed, both fits and the sensors' σ (µm).

    Raises
    ------
    CalibrationInputError
        Naming the input in `field`: bad shapes or labels, a threshold outside (0°, 90°), an unknown method,
        a bootstrap count over its limit, an axis with too few points or rows that move another encoder, or
        two fitted lines that are parallel.
    """
    labels = _check_axis_labels(axis)
    n = len(labels)
    encoder_um = check_float_array(value=encoder_um, shape=(n, 3), field="encoder_um")
    readings_um = check_float_array(value=readings_um, shape=(n, 3), field="readings_um")
    threshold_deg = check_positive(value=threshold_deg, field="threshold_deg")
    if threshold_deg >= 90.0:
        raise CalibrationInputError(f"threshold_deg={threshold_deg} must be below 90°", field="threshold_deg")
    gross_threshold_um = check_positive(value=gross_threshold_um, field="gross_threshold_um")
    if method not in METHODS:
        raise CalibrationInputError(f"method={method!r} must be one of {', '.join(METHODS)}", field="method")
    bootstrap = check_count(value=bootstrap, field="bootstrap", minimum=0)
    if bootstrap > MAX_BOOTSTRAP:
        raise CalibrationInputError(f"bootstrap={bootstrap} is over the limit of {MAX_BOOTSTRAP}", field="bootstrap")
    seed = check_count(value=seed, field="seed", minimum=0)

    per_axis = _split_axes(labels=labels, encoder_um=encoder_um, readings_um=readings_um)
    robust, sensor_sigma = _fit_robust(per_axis=per_axis, seed=seed)
    fits = {"paper": tuple(fit_line_paper(points_um=p, encoder_um=s, gross_threshold_um=gross_threshold_um,
                                          axis=AXES[k], rows=r) for k, (r, p, s) in enumerate(per_axis)),
            "robust": robust}
    fit_pairs = {name: _pairs_of(f) for name, f in fits.items()}
    fit_verdicts = {name: classify_orthogonality(pairs=p, threshold_deg=threshold_deg) for name, p in fit_pairs.items()}
    chosen = fits[method]
    other = fits["paper" if method == "robust" else "robust"]
    pairs = fit_pairs[method]
    points, straightness = _points(n_rows=n, labels=labels, per_axis=per_axis, fits=chosen, other=other)
    boot = None
    if bootstrap:
        angles = bootstrap_angles_deg(points_by_axis=[p[f.kept] for (_, p, _), f in zip(per_axis, chosen)],
                                      encoder_by_axis=[s[f.kept] for (_, _, s), f in zip(per_axis, chosen)],
                                      resamples=bootstrap, seed=seed)
        boot = summarise_bootstrap(angles_deg=angles, pairs=pairs)
    return OrthogonalityResult(
        method=method, threshold_deg=threshold_deg, gross_threshold_um=gross_threshold_um, pairs=pairs,
        verdict=fit_verdicts[method],
        squareness={key: describe_squareness(angle_deg=pairs[key]["angle_deg"], u_deg=pairs[key]["u_deg"])
                    for key, _, _ in PAIRS},
        straightness_um=straightness, points=points, eta_reference=describe_eta_reference(), fits=fits,
        fit_pairs=fit_pairs, fit_verdicts=fit_verdicts, bootstrap=boot,
        sensor_sigma_um={key: float(v) for key, v in zip("uvw", sensor_sigma)})


__all__ = ["METHODS", "OrthogonalityResult", "analyze_sweep"]
