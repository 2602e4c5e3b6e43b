"""Decisions taken on a fitted candidate (docs/full-model.md): whether the principal point is determined or
trades off against the camera map, which parameters sit outside their bounds (backlash ≥ 0, start position
in the play within ±1), and which the data cannot tell from zero."""

import numpy as np

from rigcal.calibration.grid.full_fit import FitData, FitResult
from rigcal.calibration.grid.lens import LENS_TERMS

# The principal point's prior: Gaussian about the image centre, σ = 5 % of the half diagonal (37.5 px at
# 1200×900). An optical axis further off than a few σ would be a misassembled camera.
PP_PRIOR_FRACTION = 0.05
PP_MAX_CORRELATION = 0.95    # multiple correlation with the camera map J above which pp is fixed
PP_MAX_PRIOR_SHARE = 0.5     # posterior σ above this share of the prior σ: the data do not determine pp
PP_FAR_SIGMAS = 2.0          # a principal point further from the centre than this many prior σ is reported
WEAK_SIGMAS = 2.0            # an estimate within this many u of zero is not told from zero

SHRINKABLE = ("k2", "k3", "p1", "p2") + LENS_TERMS["polynomial"] + (
    "scale_xp", "scale_xm", "scale_yp", "scale_ym", "backlash_x_um", "backlash_y_um", "squareness_rad")


def pp_prior_sigma_px(*, data: FitData) -> float:
    """Return σ of the principal point's Gaussian prior (px)."""
    return PP_PRIOR_FRACTION * data.r_norm_px


def _multiple_correlation(cov: np.ndarray, target: int, others: list[int]) -> float:
    """Return the multiple correlation of one parameter with the best linear combination of others."""
    var = cov[target, target]
    if var <= 0:
        return 0.0
    c = cov[target, others]
    inner = cov[np.ix_(others, others)]
    return float(np.sqrt(max(min(c @ np.linalg.pinv(inner, rcond=1e-12) @ c / var, 1.0), 0.0)))


def check_principal_point(*, result: FitResult, data: FitData) -> dict:
    """Return the principal-point decision: fix it (with the reason) or keep it, and the figures behind it."""
    idx = result.layout.idx
    pp_cols = [idx["pp_u_px"], idx["pp_v_px"]]
    sigma_prior = pp_prior_sigma_px(data=data)
    pp = result.x[pp_cols]
    u = np.sqrt(np.clip(np.diag(result.cov)[pp_cols], 0.0, None))
    corr = [_multiple_correlation(result.cov, k, [0, 1, 2, 3]) for k in pp_cols]
    distance = float(np.hypot(*(pp - data.centre_px)))
    figures = {"pp_u_px": float(pp[0]), "pp_v_px": float(pp[1]), "u_pp_u_px": float(u[0]), "u_pp_v_px": float(u[1]),
               "distance_from_centre_px": distance, "prior_sigma_px": sigma_prior,
               "correlation_with_camera_map": max(corr)}
    if max(corr) > PP_MAX_CORRELATION:
        reason = (f"the principal point trades off against the camera map (multiple correlation {max(corr):.3f} > "
                  f"{PP_MAX_CORRELATION}); fixed at the image centre")
        return {"fix": True, "reason": reason, "figures": figures}
    if max(u) > PP_MAX_PRIOR_SHARE * sigma_prior:
        reason = (f"the data do not determine the principal point (u {max(u):.1f} px against the prior's "
                  f"{sigma_prior:.1f} px); fixed at the image centre")
        return {"fix": True, "reason": reason, "figures": figures}
    return {"fix": False, "far": distance > PP_FAR_SIGMAS * sigma_prior, "figures": figures,
            "reason": f"principal point {distance:.1f} px from the image centre (prior σ {sigma_prior:.1f} px)"}


def bound_violations(*, result: FitResult, fixed: dict) -> dict[str, tuple[float, str]]:
    """Return backlashes below their bound 0: name → (value to hold, reason)."""
    idx, x = result.layout.idx, result.x
    std = np.sqrt(np.clip(np.diag(result.cov), 0.0, None))
    return {b: (0.0, f"estimated below zero ({x[idx[b]]:.3g} ± {std[idx[b]]:.2g} µm); held at the bound 0")
            for b in ("backlash_x_um", "backlash_y_um") if b not in fixed and x[idx[b]] < 0}


def play_out_of_bounds(*, result: FitResult, fixed: dict) -> dict[int, tuple[int, str]]:
    """Return axes whose start play left [−b/2, b/2]: axis column → (start direction it implies, reason).

    At the bound the play was taken up before the capture, which is the model of a stated start direction.
    """
    idx, x = result.layout.idx, result.x
    out = {}
    for col, axis in enumerate("xy"):
        name, b = f"start_play_{axis}_um", x[idx[f"backlash_{axis}_um"]]
        if name in fixed or abs(x[idx[name]]) <= b / 2:
            continue
        side = 1 if x[idx[name]] > 0 else -1
        out[col] = (side, (f"fitted at {x[idx[name]]:.3g} µm, beyond half the {b:.3g} µm backlash: the play was "
                           f"taken up in {'+' if side > 0 else '−'}{axis} before the capture, and is held there"))
    return out


def is_weak(*, value: float, u: float) -> bool:
    """Return whether an estimate cannot be told from zero (|value| < WEAK_SIGMAS × its u)."""
    return abs(value) < WEAK_SIGMAS * u


def weak_parameters(*, result: FitResult, fixed: dict) -> dict[str, tuple[float, str]]:
    """Return parameters the data cannot tell from zero (|value| < 2u), to be held at zero."""
    idx, x = result.layout.idx, result.x
    std = np.sqrt(np.clip(np.diag(result.cov), 0.0, None))
    return {n: (0.0, f"|{x[idx[n]]:.3g}| < {WEAK_SIGMAS:g} × its u {std[idx[n]]:.2g}: not told from zero")
            for n in SHRINKABLE if n in idx and n not in fixed and is_weak(value=x[idx[n]], u=std[idx[n]])}


def play_without_backlash(*, fixed: dict, idx: dict) -> dict[str, tuple[float, str]]:
    """Return the start positions in the play that no longer matter because their backlash is held at zero."""
    return {f"start_play_{a}_um": (0.0, (f"the {a} backlash is held at zero, so the start position in the play "
                                         f"does not matter")) for a in "xy"
            if f"backlash_{a}_um" in fixed and f"start_play_{a}_um" not in fixed}
