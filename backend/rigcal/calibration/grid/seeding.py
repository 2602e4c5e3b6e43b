"""The coarse camera map from the seed pairs, registered without a direction prior (coarse_map.py fits J0 from
them), SIFT as the fallback on a ruler; the guided registration's gate; how pairs are named in messages."""

import numpy as np

from rigcal.calibration.errors import CalibrationDataError
from rigcal.calibration.grid.coarse_map import CoarseMap, fit_camera_map, select_seed_pairs
from rigcal.calibration.grid.keypoint_registration import register_pair
from rigcal.calibration.grid.registration import reduce_frame, register_seed
from rigcal.calibration.grid.threads import map_ordered
from rigcal.calibration.jsonable import to_jsonable

SEED_SIDE_PX = 600       # seeds are registered on frames reduced to about this larger side


def _label(names, k: int) -> str:
    return f"frame {k}" if names is None else f"frame {k} ({names[k]})"


def pairs_text(items: list[tuple[int, int, str]], names, limit: int = 12) -> str:
    """Return pairs (i, j, why) as message text, naming the frames' files when known."""
    text = "; ".join(f"{_label(names, i)} – {_label(names, j)}: {why}" for i, j, why in items[:limit])
    return text + (f"; and {len(items) - limit} more" if len(items) > limit else "")


def seed_factor(width: int, height: int) -> int:
    """Return the reduction factor of the seed frames."""
    return max(1, round(max(width, height) / SEED_SIDE_PX))


def find_coarse_map(pool, norm, positions_um, nominal, features, names, check) -> tuple[CoarseMap, list[dict]]:
    """Register the seed pairs without a direction prior and find J0 (coarse_map.py); SIFT is the fallback."""
    height, width = norm.shape
    seeds = select_seed_pairs(positions_um=positions_um, nominal_um_per_px=nominal, width_px=width, height_px=height)
    if not seeds:
        raise CalibrationDataError("no two frames are close enough to overlap at the nominal scale "
                                   f"({nominal} µm/px): check nominal_um_per_px and the positions")
    f = seed_factor(width, height)
    frames = sorted({k for pair in seeds for k in pair})
    small = dict(zip(frames, map_ordered(pool, lambda k: reduce_frame(image=norm[k], factor=f), frames,
                                          lambda _n: None, check)))

    def one(pair):
        i, j = pair
        expected = float(np.linalg.norm(positions_um[j] - positions_um[i]) / nominal)
        return register_seed(small_a=small[i], small_b=small[j], factor=f, expected_norm_px=expected)

    regs = map_ordered(pool, one, seeds, lambda _n: None, check)
    shifts = {p: np.array([r.dx_px, r.dy_px]) for p, r in zip(seeds, regs) if r.ok}
    report = [{"i": i, "j": j, "method": "phase correlation", "ok": r.ok, "reason": r.reason,
               "dx_px": to_jsonable(r.dx_px), "dy_px": to_jsonable(r.dy_px), "ncc": to_jsonable(r.ncc)}
              for (i, j), r in zip(seeds, regs)]
    try:
        return fit_camera_map(shifts=shifts, positions_um=positions_um, nominal_um_per_px=nominal), report
    except ValueError as first:
        pc_error = f"{first}; {len(shifts)} of {len(seeds)} seed pairs registered"  # `first` dies with the block
        if not features:
            failed = [(i, j, r.reason) for (i, j), r in zip(seeds, regs) if not r.ok]
            pairs = f" ({pairs_text(failed, names)})" if failed else ""
            raise CalibrationDataError(f"the coarse camera map cannot be found: {first}; {len(shifts)} of "
                                       f"{len(seeds)} seed pairs registered{pairs}") from None
    # A periodic sample (the ruler) can defeat whole-frame correlation; its non-periodic marks carry SIFT.
    sift = map_ordered(pool, lambda p: register_pair(features_a=features[p[0]], features_b=features[p[1]]), seeds,
                        lambda _n: None, check)
    for (i, j), r in zip(seeds, sift):
        report.append({"i": i, "j": j, "method": "SIFT", "ok": r.ok, "reason": r.reason, "dx_px": to_jsonable(r.dx_px),
                       "dy_px": to_jsonable(r.dy_px), "ncc": None})
    shifts = {p: np.array([r.dx_px, r.dy_px]) for p, r in zip(seeds, sift) if r.ok}
    try:
        return fit_camera_map(shifts=shifts, positions_um=positions_um, nominal_um_per_px=nominal), report
    except ValueError as exc:
        raise CalibrationDataError(f"the coarse camera map cannot be found by phase correlation ({pc_error}) or by "
                                   f"SIFT ({exc}; {len(shifts)} of {len(seeds)} seed pairs registered)") from None


def guided_gate_px(coarse: CoarseMap, factor: int, width: int, height: int) -> float:
    """Return the guided registration's gate (px) about the coarse map's prediction."""
    # The prior's error: the seeds' scatter about J0 (stage errors, backlash) plus the reduced frames' pixel.
    gate = max(3.0 * coarse.residual_rms_px, 1.5 * coarse.residual_max_px) + 2.0 * factor + 4.0
    return float(np.clip(gate, 8.0, 0.25 * min(width, height)))
