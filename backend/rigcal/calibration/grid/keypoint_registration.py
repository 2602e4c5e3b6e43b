"""Pure-translation registration of a frame pair from its SIFT keypoints (paper 000 §4.1B).

A registration is the displacement of the content from frame a to frame b (u_b − u_a, v_b − v_a) in
pixels, found by RANSAC over one-match translation hypotheses. A prior shift with a gate restricts the
candidate matches to those that agree with it, which stops the ruler's periodic grid from aliasing; without
a prior the ruler's non-periodic marks carry the match. A gate that misses the true shift can still hold the
grid's look-alike a pitch away: a gated consensus that the distinctive keypoints do not support is refused
as an alias rather than returned as a registration.
"""

from dataclasses import dataclass

import numpy as np

from rigcal.calibration.errors import CalibrationInputError
from rigcal.calibration.grid.sift import FrameFeatures, match_descriptors, match_near_shift, select_distinctive

_MIN_INLIERS = 8
_MAX_HYPOTHESES = 300  # one-match hypotheses: all-outlier draws are hopeless already at 10 % inliers
_REFINE_ROUNDS = 6
_AMBIGUITY = 0.67  # a rival consensus this large (relative) makes the registration not ok
_FINE_GATE_PX = 6.0
_GATED_CANDIDATES = 12.0  # above this many keypoints per gate, gating follows a global match instead
# A gated consensus whose distinctive keypoints agree at less than this share of the rate the others do is a
# grid alias (measured on the ruler: 0.65–0.72 of the marks agree at the true shift, ≤ 0.04 a pitch off).
_MARK_SHARE = 0.25


@dataclass(frozen=True)
class PairRegistration:
    """The content displacement from frame a to frame b and the RANSAC consensus behind it."""

    dx_px: float
    dy_px: float
    n_matches: int
    n_inliers: int
    points_a_px: np.ndarray
    points_b_px: np.ndarray
    ok: bool
    reason: str


def _refine(d: np.ndarray, est: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the inliers within tol of a translation and their mean, iterated to a fixed point."""
    est = np.asarray(est, np.float64)
    inl = np.sum((d - est) ** 2, axis=1) <= tol * tol
    for _ in range(_REFINE_ROUNDS):
        if not inl.any():
            break
        est = d[inl].mean(axis=0)
        new = np.sum((d - est) ** 2, axis=1) <= tol * tol
        if np.array_equal(new, inl):
            break
        inl = new
    return inl, est


def _consensus(d: np.ndarray, tol: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Return the inlier mask and translation of the best one-match hypothesis (RANSAC), refined by inlier means."""
    hyp = d if len(d) <= _MAX_HYPOTHESES else d[rng.choice(len(d), _MAX_HYPOTHESES, replace=False)]
    counts = np.zeros(len(hyp), np.int64)
    for s in range(0, len(hyp), 256):
        diff = d[None, :, :] - hyp[s:s + 256, None, :]
        counts[s:s + 256] = np.count_nonzero(np.einsum("hnk,hnk->hn", diff, diff) <= tol * tol, axis=1)
    return _refine(d, hyp[int(np.argmax(counts))], tol)


def _agreement(fa: FrameFeatures, fb: FrameFeatures, est: np.ndarray, gate_px: float, ratio: float) -> float | None:
    """Return the share of a's keypoints predicted inside b that match within gate_px of a + est (None: too few)."""
    inside = np.all((fa.keypoints_px + est >= 0) & (fa.keypoints_px + est < (fb.width_px, fb.height_px)), axis=1)
    if inside.sum() < _MIN_INLIERS:
        return None
    ia, _ = match_near_shift(features_a=fa, features_b=fb, shift_px=est, gate_px=gate_px, ratio=ratio)
    return len(ia) / float(inside.sum())


def _alias_reason(fa: FrameFeatures, fb: FrameFeatures, est: np.ndarray, gate_px: float, ratio: float) -> str:
    """Return why a gated consensus is a periodic alias, or "" when its distinctive keypoints agree with it.

    A gate that excludes the true shift may still hold a look-alike of the ruler's grid one pitch away: the
    crossings match there, the non-periodic marks (the large, distinctive keypoints) do not.
    """
    every = _agreement(fa, fb, est, gate_px, ratio)
    marks = _agreement(select_distinctive(features=fa), select_distinctive(features=fb), est, gate_px, ratio)
    if every is None or marks is None or marks >= _MARK_SHARE * every:
        return ""
    return (f"aliased: at ({est[0]:.1f}, {est[1]:.1f}) px {every:.0%} of the keypoints agree but only {marks:.0%} "
            "of the distinctive ones; the gate likely excludes the true shift")


def register_pair(*, features_a: FrameFeatures, features_b: FrameFeatures,
                  prior_shift_px: tuple[float, float] | np.ndarray | None = None, gate_px: float | None = None,
                  ratio: float = 0.75, ransac_px: float = 2.0) -> PairRegistration:
    """Return the pure translation of content from frame a to frame b by SIFT matching and RANSAC."""
    if not (0.0 < ratio <= 1.0):
        raise CalibrationInputError(f"ratio must lie in (0, 1], got {ratio}", field="ratio")
    if not ransac_px > 0:
        raise CalibrationInputError(f"ransac_px must be > 0, got {ransac_px}", field="ransac_px")
    if gate_px is not None and prior_shift_px is None:
        raise CalibrationInputError("gate_px needs prior_shift_px", field="gate_px")
    empty = np.zeros((0, 2), np.float64)
    tol = float(ransac_px)
    rng = np.random.default_rng(0)

    def fail(reason: str, n_matches: int = 0) -> PairRegistration:
        return PairRegistration(float("nan"), float("nan"), n_matches, 0, empty, empty, False, reason)

    if len(features_a.keypoints_px) < 2 or len(features_b.keypoints_px) < 2:
        return fail("too few features in a frame")
    # Stage 1, coarse: gated by the prior, or else global matching of the large (distinctive) keypoints.
    if prior_shift_px is not None:
        prior = np.asarray(prior_shift_px, np.float64).reshape(2)
        if not np.all(np.isfinite(prior)):
            raise CalibrationInputError(f"prior_shift_px must be finite, got {prior_shift_px}", field="prior_shift_px")
        gate = float(gate_px) if gate_px is not None else max(64.0, 0.2 * float(np.hypot(*prior)))
        if not gate > 0:
            raise CalibrationInputError(f"gate_px must be > 0, got {gate_px}", field="gate_px")
        density = len(features_b.keypoints_px) / float(features_b.width_px * features_b.height_px)
        if density * np.pi * gate * gate <= _GATED_CANDIDATES:
            sa, sb = features_a, features_b
            ia, ib = match_near_shift(features_a=sa, features_b=sb, shift_px=prior, gate_px=gate, ratio=ratio)
        else:  # a wide gate: match the distinctive keypoints globally, keep those that agree with the prior
            sa, sb = select_distinctive(features=features_a), select_distinctive(features=features_b)
            ia, ib = match_descriptors(descriptors_a=sa.descriptors, descriptors_b=sb.descriptors, ratio=ratio)
            near = np.sum((sb.keypoints_px[ib] - sa.keypoints_px[ia] - prior) ** 2, axis=1) <= gate * gate
            ia, ib = ia[near], ib[near]
    else:
        sa, sb = select_distinctive(features=features_a), select_distinctive(features=features_b)
        ia, ib = match_descriptors(descriptors_a=sa.descriptors, descriptors_b=sb.descriptors, ratio=ratio)
    if len(ia) < _MIN_INLIERS:
        return fail(f"only {len(ia)} matches pass the ratio test (need {_MIN_INLIERS})", len(ia))
    pa = sa.keypoints_px[ia].astype(np.float64)
    pb = sb.keypoints_px[ib].astype(np.float64)
    inl, est = _consensus(pb - pa, tol, rng)
    n_coarse = int(inl.sum())
    if n_coarse < _MIN_INLIERS:
        return fail(f"only {n_coarse} RANSAC inliers (need {_MIN_INLIERS})", len(ia))
    # A periodic grid can give a second consensus a pitch away; refuse when it rivals the first.
    d = pb - pa
    rest = np.sum((d - est) ** 2, axis=1) > (4 * tol) ** 2
    if rest.sum() >= _MIN_INLIERS:
        inl2, est2 = _consensus(d[rest], tol, rng)
        if inl2.sum() >= _AMBIGUITY * n_coarse:
            return fail(f"ambiguous: a second consensus at ({est2[0]:.1f}, {est2[1]:.1f}) px has "
                        f"{int(inl2.sum())} inliers against {n_coarse}", len(ia))
    best = (len(ia), inl, est, pa, pb)
    # Stage 2, fine: every keypoint, gated tightly about the coarse shift (well inside any grid period).
    ja, jb = match_near_shift(features_a=features_a, features_b=features_b, shift_px=est,
                              gate_px=max(3.0 * tol, _FINE_GATE_PX), ratio=ratio)
    if len(ja) >= _MIN_INLIERS:
        qa = features_a.keypoints_px[ja].astype(np.float64)
        qb = features_b.keypoints_px[jb].astype(np.float64)
        fine_inl, fine_est = _refine(qb - qa, est, tol)
        if fine_inl.sum() >= n_coarse:
            best = (len(ja), fine_inl, fine_est, qa, qb)
    n_matches, inl, est, pa, pb = best
    if prior_shift_px is not None:
        alias = _alias_reason(features_a, features_b, est, max(3.0 * tol, _FINE_GATE_PX), ratio)
        if alias:
            return fail(alias, n_matches)
    return PairRegistration(float(est[0]), float(est[1]), n_matches, int(inl.sum()), pa[inl], pb[inl],
                            True, "ok")
