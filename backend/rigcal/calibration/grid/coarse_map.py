"""The coarse camera map J0 (px per µm) from the positions, the nominal scale and a few unguided registrations.

Seeds are pairs chosen from the positions (not from file order) so that their moves point in every direction
the capture has. With the nominal scale s known, J0 = R(θ)·F / s up to stage errors, where the mirror F is one
of two discrete candidates and θ is free: every seed proposes (F, θ), the proposal most seeds agree with wins,
and J0 is then fitted (2×2, least squares) over the seeds that agree. docs/registration.md explains it.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rigcal.calibration.errors import CalibrationDataError

MAX_SEEDS = 24
MIN_SEED_FRACTION = 0.1      # a seed's move must be ≥ this share of the smaller frame side (direction known)
AGREE_REL = 0.08             # a seed agrees with (F, θ) within 8 % of its length (scale, stage errors) + …
AGREE_PX = 6.0               # … 6 px (backlash, the reduced frames' pixel)
FLIPS = (np.eye(2), np.diag([1.0, -1.0]))


@dataclass(frozen=True)
class CoarseMap:
    """J0 and how it was found: the seeds that agree, the mirror choice, θ, and the residual scatter."""

    J0_px_per_um: np.ndarray
    flip: bool
    theta_deg: float
    inliers: tuple[tuple[int, int], ...]
    residual_rms_px: float   # of the seeds J0 was fitted to
    residual_max_px: float   # the largest among all seeds that agreed with (F, θ)


def _direction_bins(d: np.ndarray) -> np.ndarray:
    """Eight bins of a move's direction modulo 180° (a move and its reverse say the same about θ)."""
    return (np.floor((np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0) / 22.5)).astype(int)


def select_seed_pairs(*, positions_um: np.ndarray, nominal_um_per_px: float, width_px: int, height_px: int,
                      max_seeds: int = MAX_SEEDS) -> list[tuple[int, int]]:
    """Return pairs to register without a direction prior: the shortest moves in each direction bin.

    A move longer than the frame's larger side cannot overlap at any rotation; one shorter than a tenth of
    the smaller side says little about the direction. Distinct moves are preferred, so that a plan that
    revisits positions does not spend every seed on the same vector.
    """
    p = np.asarray(positions_um, float)
    near = np.array(sorted(cKDTree(p).query_pairs(r=max(width_px, height_px) * nominal_um_per_px)), int)
    if not len(near):
        return []
    i, j = near[:, 0], near[:, 1]
    d = (p[j] - p[i]) / nominal_um_per_px
    length = np.hypot(d[:, 0], d[:, 1])
    short = (length >= MIN_SEED_FRACTION * min(width_px, height_px)) & (length < 0.97 * min(width_px, height_px))
    ok = short
    if len(set(_direction_bins(d[short]).tolist())) < 2:
        # Moves shorter than the smaller side overlap at any rotation; only if they all point one way are
        # the longer ones (which overlap only at some rotations) tried as well.
        ok = (length >= MIN_SEED_FRACTION * min(width_px, height_px)) & (length < max(width_px, height_px))
    i, j, d, length = i[ok], j[ok], d[ok], length[ok]
    if not len(i):
        return []
    bins = _direction_bins(d)
    keys = [tuple(np.round(v / 4.0)) for v in d]
    chosen: list[int] = []
    for distinct in (True, False):  # first one pair per distinct move, then repeats of moves
        queues = [list(np.flatnonzero(bins == b)[np.argsort(length[bins == b], kind="stable")]) for b in range(8)]
        seen = {keys[k] for k in chosen}
        while len(chosen) < max_seeds and any(queues):
            for q in queues:
                while q:
                    k = q.pop(0)
                    if k not in chosen and not (distinct and keys[k] in seen):
                        chosen.append(k)
                        seen.add(keys[k])
                        break
                if len(chosen) >= max_seeds:
                    break
    return sorted((int(i[k]), int(j[k])) for k in chosen)


def _rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def fit_camera_map(*, shifts: dict[tuple[int, int], np.ndarray], positions_um: np.ndarray,
                   nominal_um_per_px: float) -> CoarseMap:
    """Return the (F, θ) most seeds agree with, and J0 fitted over those seeds; CalibrationDataError if undetermined."""
    keys = sorted(shifts)
    if not keys:
        raise CalibrationDataError("no seed pair registered")
    m = np.array([shifts[k] for k in keys], float)
    dp = np.array([positions_um[j] - positions_um[i] for i, j in keys], float)
    best = None
    for f_idx, F in enumerate(FLIPS):
        fd = dp @ F.T / nominal_um_per_px
        for k in range(len(keys)):
            theta = np.arctan2(m[k, 1], m[k, 0]) - np.arctan2(fd[k, 1], fd[k, 0])
            pred = fd @ _rotation(theta).T
            err = np.linalg.norm(m - pred, axis=1)
            agree = err <= AGREE_REL * np.linalg.norm(pred, axis=1) + AGREE_PX
            score = (int(agree.sum()), -float(np.sum(np.minimum(err, 50.0))))
            if best is None or score > best[0]:
                best = (score, f_idx, theta, agree)
    assert best is not None  # keys is not empty, so one seed was scored
    (count, _), f_idx, theta, agree = best
    if count == 0:
        # A rotation or a mirror keeps a move's length, so a seed whose shift is not |ΔP|/s long agrees with no
        # (F, θ), not even its own (a look-alike found by features, or a nominal scale far off).
        lengths = ", ".join(f"{np.hypot(*m[k]):.0f} px for {np.hypot(*dp[k]) / nominal_um_per_px:.0f} px"
                            for k in range(min(len(keys), 6)))
        raise CalibrationDataError(f"no seed shift has the length the nominal scale ({nominal_um_per_px} µm/px) "
                                   f"predicts within {AGREE_REL:.0%} + {AGREE_PX:.0f} px: {lengths}")
    inl_dp = dp[agree]
    if np.linalg.matrix_rank(inl_dp, tol=1e-6 * max(1.0, float(np.abs(inl_dp).max()))) < 2:
        raise CalibrationDataError(f"the {int(agree.sum())} seed pair(s) that agree all move along one direction, so "
                                   "the "
                                   "mirror flip and the camera map cannot be determined")
    keep = agree.copy()
    for _ in range(2):  # least squares, then a 3-MAD trim of the seeds the consensus admitted loosely
        sol, *_ = np.linalg.lstsq(dp[keep], m[keep], rcond=None)
        err = np.linalg.norm(m - dp @ sol, axis=1)
        mad = float(np.median(np.abs(err[keep] - np.median(err[keep]))))
        trimmed = agree & (err <= np.median(err[keep]) + 3.0 * 1.4826 * mad + 1.0)
        if np.linalg.matrix_rank(dp[trimmed], tol=1e-6 * max(1.0, float(np.abs(dp).max()))) < 2:
            break
        keep = trimmed
    sol, *_ = np.linalg.lstsq(dp[keep], m[keep], rcond=None)
    J0 = sol.T
    resid = np.linalg.norm(m - dp @ J0.T, axis=1)
    return CoarseMap(J0_px_per_um=J0, flip=bool(f_idx == 1), theta_deg=float(np.degrees(theta)),
                     inliers=tuple(k for k, a in zip(keys, keep) if a),
                     residual_rms_px=float(np.sqrt(np.mean(resid[keep]**2))),
                     residual_max_px=float(resid[agree].max()))
