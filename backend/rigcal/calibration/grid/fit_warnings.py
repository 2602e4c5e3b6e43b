"""The warnings a coefficient set carries (docs/full-model.md, "Warnings"): each a code, a level ("warning":
the technician should act or know the compensation is limited; "info": a decision the fit took), a message,
and the figures behind it."""

import numpy as np

from rigcal.calibration.grid.fit_checks import is_weak
from rigcal.calibration.grid.fit_residuals import TAIL_NAMES
from rigcal.calibration.grid.full_fit import FitData, FitResult
from rigcal.calibration.lines import MAX_TILT_DEG as LINE_SEARCH_DEG

CAMERA_KEYS = ("theta_deg", "um_per_px_x", "um_per_px_y", "shear")  # J as the set reports it (fit_summary.py)

# Correspondence RMS above this multiple of what the image noise predicts. Lucas–Kanade does not reach the
# Cramér–Rao bound: on rendered frames whose field the model holds it lands at 1.5–2.2× (docs/full-model.md).
RESIDUAL_RATIO = 3.0
LINE_RATIO = 0.05          # moves within this ratio of singular values lie along one line
DEGENERATE_CORRELATION = 0.999
# Without a ruler: multiple correlation of the mean stage scale with the lens terms above which the lens can
# carry the scale (correspondences only in edge strips, a small overlap) and the set says so.
SCALE_LENS_CORRELATION = 0.95
STAGE_SCALES = ("scale_xp", "scale_xm", "scale_yp", "scale_ym")


def _warning(code: str, level: str, message: str, **figures) -> dict:
    return {"code": code, "level": level, "message": message, "figures": figures}


def predicted_corr_px(*, data: FitData, final: FitResult) -> float | None:
    """Return the correspondence RMS the image noise predicts for the kept correspondences (px), or None."""
    if data.corr_sigma_px is None or not final.corr_keep.any():
        return None
    return float(np.sqrt(np.mean(data.corr_sigma_px[final.corr_keep] ** 2)))


def _residual(data: FitData, final: FitResult) -> list[dict]:
    rms = final.rms["corr_px"]
    predicted = predicted_corr_px(data=data, final=final)
    if predicted is None or rms <= RESIDUAL_RATIO * predicted:
        return []
    return [_warning("residual_high", "warning",
                     f"correspondence residual {rms:.3f} px is {rms / predicted:.1f}× what the image noise predicts "
                     f"({predicted:.3f} px): the model leaves part of the field unexplained, or the frames moved "
                     f"or deformed between exposures", rms_corr_px=rms, predicted_px=predicted,
                     ratio=rms / predicted)]


def _geometry(data: FitData) -> list[dict]:
    moves = data.commands_um[1:][np.any(data.commands_um[1:] != 0, axis=1)]
    if len(moves) == 0:
        return [_warning("degenerate_geometry", "warning", "the capture has no moves between frames", moves=0)]
    s = np.linalg.svd(moves, compute_uv=False)
    ratio = float(s[-1] / s[0]) if len(s) > 1 else 0.0
    if ratio >= LINE_RATIO:
        return []
    direction = np.linalg.svd(moves)[2][0]
    angle = float(np.degrees(np.arctan2(direction[1], direction[0])))
    return [_warning("degenerate_geometry", "warning",
                     f"all moves lie along one line (at {angle:.1f}° in the stage frame; singular-value ratio "
                     f"{ratio:.3f}): the camera map across it and the other axis's errors rest on the ruler or on "
                     f"nothing", singular_value_ratio=ratio, direction_deg=angle, moves=len(moves))]


def _correlated(final: FitResult, data: FitData, camera_grad: np.ndarray) -> list[dict]:
    layout = final.layout
    # Without a ruler J is held to a rotation at the nominal scale, so its elements trade off by construction.
    # The ruler's placement and the stage offset are nuisances: one that follows a rig parameter one-for-one
    # (the ruler's rotation is the lines' angle minus the camera's) is determined through it, and the rig
    # parameter's own u already holds what that costs.
    start = 4 if data.scale_from_nominal else 0
    idx = [k for k in range(start, layout.n_globals) if final.free[k] and layout.names[k] not in TAIL_NAMES]
    names = [layout.names[k] for k in idx]
    cov = final.cov[np.ix_(idx, idx)]
    if idx[:4] == [0, 1, 2, 3]:
        # J's elements are judged as θ, µm/px and shear: through a camera near ±90° j11 and j22 are both s·cos θ
        # and follow θ together, which is no degeneracy of the camera.
        T = np.eye(len(idx))
        T[:4, :4] = camera_grad
        cov = T @ cov @ T.T
        names[:4] = CAMERA_KEYS
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(sd, sd)
    np.fill_diagonal(corr, 0.0)
    pairs = [(names[a], names[b], float(corr[a, b]))
             for a, b in zip(*np.nonzero(np.triu(np.abs(corr) > DEGENERATE_CORRELATION)))]
    if not pairs:
        return []
    text = ", ".join(f"{a}/{b} ({c:+.4f})" for a, b, c in pairs)
    return [_warning("degenerate_parameters", "warning",
                     f"the capture cannot separate {text}: their values trade off one-for-one",
                     pairs=[{"a": a, "b": b, "correlation": c} for a, b, c in pairs])]


def scale_lens_correlation(*, fit: FitResult) -> float | None:
    """Return the multiple correlation of the mean stage scale error with the free lens terms and pp, or None.

    Taken on the fit with every parameter free (the one the uncertainties come from): a term held afterwards
    because it was not told from zero was still free to carry the scale.
    """
    layout, free = fit.layout, fit.free
    scales = [layout.idx[n] for n in STAGE_SCALES if free[layout.idx[n]]]
    lens = [k for k in list(range(layout.lens.start, layout.lens.stop)) + [layout.idx["pp_u_px"],
                                                                           layout.idx["pp_v_px"]] if free[k]]
    if not scales or not lens:
        return None
    g = np.zeros(len(fit.x))
    g[scales] = 1.0 / len(scales)
    var = float(g @ fit.cov @ g)
    if var <= 0:
        return None
    c = fit.cov[lens] @ g
    inner = fit.cov[np.ix_(lens, lens)]
    return float(np.sqrt(np.clip(c @ np.linalg.pinv(inner, rcond=1e-12, hermitian=True) @ c / var, 0.0, 1.0)))


def _scale_lens(r: float | None, data: FitData) -> list[dict]:
    if not data.scale_from_nominal:
        return []  # a ruler fixes the scale in the image, apart from the lens
    if r is None or r <= SCALE_LENS_CORRELATION:
        return []
    return [_warning("scale_lens_tradeoff", "warning",
                     f"without a ruler the lens model and the stage scale trade off (multiple correlation {r:.3f} > "
                     f"{SCALE_LENS_CORRELATION}): the overlaps do not separate a magnification from the distortion, "
                     f"so any error the models do not hold (a position-dependent stage error, a field beyond the "
                     f"lens model) goes into the stage scales and the field inside the frame, beyond their "
                     f"uncertainties; a ruler in view, or larger overlaps, separate them", correlation=r)]


def _ruler_unused(data: FitData, values: dict) -> list[dict]:
    """Warn when the capture states a ruler but no frame showed its lines: the scale is then the nominal one."""
    pitch = data.ruler_stated_pitch_um
    if not pitch or data.has_ruler:
        return []
    off_axis = abs((values["theta_deg"] + 45.0) % 90.0 - 45.0)  # the ruler lies along the stage axes
    return [_warning("ruler_not_used", "warning",
                     f"the capture states a {pitch:g} µm ruler, but no frame showed its lines (they are searched "
                     f"within ±{LINE_SEARCH_DEG:g}° of the image axes; the camera is turned {off_axis:.1f}° from the "
                     f"nearest one): the scale and the stage errors rest on the nominal µm/px, not on the ruler",
                     ruler_pitch_um=pitch, off_axis_deg=off_axis, line_search_deg=LINE_SEARCH_DEG)]


def _lens(selection: dict) -> list[dict]:
    scores = selection.get("cv_rms_px")
    if not scores:
        return [_warning("lens_model_chosen", "info", f"lens model {selection['chosen']}: {selection['rule']}",
                         chosen=selection["chosen"])]
    chosen = selection["chosen"]
    others = ", ".join(f"{k} {v:.4f} px" for k, v in scores.items() if k != chosen)
    gain = selection.get("gain_over_runner_up")
    how = f"; {gain:+.1%} against the runner-up" if gain is not None else ""
    return [_warning("lens_model_chosen", "info",
                     f"lens model {chosen} chosen by {selection['method']}: held-out RMS {scores[chosen]:.4f} px "
                     f"(others: {others}){how}", chosen=chosen, cv_rms_px=scores,
                     gain_over_runner_up=gain)]


def _principal_point(pp: dict | None, chosen: str) -> list[dict]:
    """Warn about the principal point of the chosen lens model; only the radial kind fits one.

    When another kind is chosen it holds the field about the image centre, and a radial candidate whose centre
    ran off is a note on the choice (level info), not a doubt about the set: a shifted centre and tangential
    terms are the same field to first order.
    """
    if pp is None:
        return []
    if chosen == "radial" and pp["fix"]:
        return [_warning("principal_point_fixed", "warning", pp["reason"], **pp["figures"])]
    if not pp.get("far"):
        return []
    if chosen == "radial":
        return [_warning("principal_point_far", "warning", f"radial model: {pp['reason']}: far for a microscope "
                         f"camera; check the optics", chosen=chosen, **pp["figures"])]
    return [_warning("principal_point_far", "info", f"the radial candidate put its centre off ({pp['reason']}); "
                     f"the {chosen} model, chosen, explains the field about the image centre", chosen=chosen,
                     **pp["figures"])]


def _stage(unmeasured: dict, held: dict, values: dict, uncertainties: dict, stated: tuple[int, int]) -> list[dict]:
    out = []
    if unmeasured:
        text = "; ".join(f"{k}: {v}" for k, v in unmeasured.items())
        out.append(_warning("parameters_not_determined", "warning",
                            f"the capture cannot determine {', '.join(unmeasured)} ({text}); moves that depend on "
                            f"them are compensated without them and say so", parameters=dict(unmeasured)))
    for name, reason in held.items():
        if name.startswith("backlash") and "below zero" in reason:
            out.append(_warning("backlash_at_bound", "info", f"{name} {reason}", parameter=name))
        if name.startswith("start_play") and "taken up" in reason:
            out.append(_warning("start_play_at_bound", "info", f"{name} {reason}", parameter=name))
    for col, axis in enumerate("xy"):
        name = f"first_move_lost_motion_{axis}_um"
        if not stated[col] and name in values and values.get(f"backlash_{axis}_um", 0.0) > 0:
            out.append(_warning("start_direction_unknown", "info",
                                f"start direction on {axis} unknown: the first {axis} move lost "
                                f"{values[name]:.3g} ± {uncertainties[name]:.2g} µm of the "
                                f"{values[f'backlash_{axis}_um']:.3g} µm backlash (fitted, not assumed half)",
                                axis=axis, lost_motion_um=values[name], u_um=uncertainties[name],
                                backlash_um=values[f"backlash_{axis}_um"]))
    return out


def _held_backlash(held: dict, estimates: dict, repeat_sigma_um: float) -> list[dict]:
    """Warn where a backlash held at zero (not told from zero) was estimated above the stage's repeatability.

    Held, every reversal of that axis misses by the true backlash; an estimate above the repeatability says
    that miss may be the larger error of a reversing move, which the technician must know.
    """
    out = []
    for axis in "xy":
        name = f"backlash_{axis}_um"
        if name not in held or name not in estimates:
            continue
        value, u = estimates[name]  # from the fit that still had it free, as weak_parameters judged it
        if not is_weak(value=value, u=u) or value <= repeat_sigma_um:
            continue
        out.append(_warning("backlash_not_resolved", "warning",
                            f"the {axis} backlash is held at zero because the capture cannot tell it from zero "
                            f"({value:.3g} ± {u:.2g} µm), but that estimate exceeds the stage's repeatability "
                            f"({repeat_sigma_um:.3g} µm): a move that reverses {axis} may miss by about "
                            f"{value:.2g} µm; a capture that reverses {axis} more often (the reversal plan) "
                            f"resolves it", axis=axis, estimate_um=value, u_um=u,
                            repeat_sigma_um=repeat_sigma_um))
    return out


def _noise(values: dict, uncertainties: dict) -> list[dict]:
    sl, sm = values["sigma_landing_um"], values["sigma_move_um"]
    ul, um = uncertainties["sigma_landing_um"], uncertainties["sigma_move_um"]
    fmt = lambda v, u: f"{v:.3g}" + (f" ± {u:.2g}" if u is not None else "")
    resolved = um is not None and sm > 2 * um  # a per-move part told from zero
    kind = ("mostly accumulating per move (an open-loop drive)" if resolved and sm > sl else
            "per landing and per move" if resolved else "per landing (no per-move part told from zero)")
    return [_warning("stage_noise", "info", f"stage noise {kind}: per landing {fmt(sl, ul)} µm, per move "
                     f"(accumulating) {fmt(sm, um)} µm", sigma_landing_um=sl, sigma_move_um=sm,
                     u_sigma_landing_um=ul, u_sigma_move_um=um)]


def build_warnings(*, data: FitData, final: FitResult, pp: dict | None, selection: dict, unmeasured: dict,
                   held: dict, held_estimates: dict, values: dict, uncertainties: dict,
                   stated_start_dir: tuple[int, int], scale_lens_r: float | None,
                   camera_grad: np.ndarray) -> list[dict]:
    """Return the coefficient set's warnings, those a technician must read first.

    `held_estimates` maps each parameter held by the settling to its value and u in the fit that still had it
    free (µm or as named); `scale_lens_r` is scale_lens_correlation of that fit; `camera_grad` the gradient of
    θ, µm/px and shear with respect to J's elements at the final fit.
    """
    found = (_residual(data, final) + _geometry(data) + _correlated(final, data, camera_grad)
             + _scale_lens(scale_lens_r, data) + _ruler_unused(data, values)
             + _principal_point(pp, selection["chosen"])
             + _stage(unmeasured, held, values, uncertainties, stated_start_dir)
             + _held_backlash(held, held_estimates, values["repeat_sigma_um"]) + _lens(selection)
             + _noise(values, uncertainties))
    return sorted(found, key=lambda w: w["level"] != "warning")
