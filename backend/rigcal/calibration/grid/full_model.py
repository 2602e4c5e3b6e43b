"""The full rig model (docs/full-model.md): fit every lens-model candidate, choose one by cross-validation,
settle bounds and what the data cannot tell from zero, derive the camera quantities with uncertainties, and
invert the model exactly for compensation."""

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from rigcal.calibration.grid.fit_checks import (
    bound_violations,
    check_principal_point,
    play_out_of_bounds,
    play_without_backlash,
    pp_prior_sigma_px,
    weak_parameters,
)
from rigcal.calibration.grid.fit_residuals import lens_from_vector, make_layout
from rigcal.calibration.grid.fit_setup import find_unmeasured, fixed_by_setup, free_mask, initial_vector
from rigcal.calibration.grid.fit_summary import describe_camera, summarise_fit
from rigcal.calibration.grid.full_fit import FitData, FitResult, Weights, fit_full_model
from rigcal.calibration.grid.lens import FITS_PP, LENS_KINDS, LENS_TERMS, LensModel, project_field, undistort_points
from rigcal.calibration.grid.lens_selection import MIN_PAIRS, choose_lens_model, count_pairs, cross_validate
from rigcal.calibration.grid.stage_model import StageErrors, command_for_displacement

__all__ = ["FullModel", "compensation_warnings", "describe_camera", "find_unmeasured", "fit_rig_model",
           "full_command_for_click", "full_command_for_displacement"]


@dataclass(frozen=True)
class FullModel:
    """The fitted full rig model; `values` and `uncertainties` are keyed by parameter name with units."""

    j_px_per_um: tuple[float, float, float, float]
    distortion: LensModel
    stage: StageErrors
    repeat_sigma_um: float
    width_px: int
    height_px: int
    ruler_in_view: bool
    values: dict = field(default_factory=dict)
    uncertainties: dict = field(default_factory=dict)
    zeroed: tuple[str, ...] = ()
    stats: dict = field(default_factory=dict)
    not_determined: dict = field(default_factory=dict)   # parameter → why the capture cannot determine it
    fixed: dict = field(default_factory=dict)            # parameter → why it was held (bounds, zero, pp)
    lens_selection: dict = field(default_factory=dict)
    warnings: tuple[dict, ...] = ()

    @property
    def J(self) -> np.ndarray:
        """Return the camera map (px per µm)."""
        return np.array(self.j_px_per_um, dtype=float).reshape(2, 2)


# A candidate that misfits (a radial model of a scan field) creeps along a valley for a hundred iterations;
# its cross-validation score is taken where it stands after this many (the chosen one is refitted to the end).
CANDIDATE_MAX_ITER = 25


@dataclass(frozen=True)
class _Candidate:
    result: FitResult
    fixed: dict
    pp: dict | None


def _fit_candidate(*, kind: str, data: FitData, J0: np.ndarray, unmeasured: dict,
                   warm: FitResult | None, check_cancel=None) -> _Candidate:
    """Fit one lens-model kind with every parameter the plan allows free; fix pp if it trades off."""
    layout = make_layout(kind)
    x0 = initial_vector(data=data, layout=layout, J0=J0, find_ruler=warm is None)
    if warm is not None:
        # Start from another candidate's camera map, stage and positions, and its field projected onto this
        # kind's terms about the image centre: a misfitting kind then starts near its own minimum.
        for name, k in warm.layout.idx.items():
            if name in layout.idx and name not in LENS_TERMS[warm.layout.kind] + ("pp_u_px", "pp_v_px"):
                x0[layout.idx[name]] = warm.x[k]
        x0[layout.n_globals:] = warm.x[warm.layout.n_globals:]
        x0[layout.lens] = project_field(lens=lens_from_vector(warm.x, warm.layout, data), kind=kind,
                                        width_px=data.width_px, height_px=data.height_px)
    fixed = fixed_by_setup(data=data, layout=layout, unmeasured=unmeasured)
    free = free_mask(layout=layout, n_params=len(x0), fixed=fixed)
    if warm is None:
        result = fit_full_model(data=data, layout=layout, x0=x0, free=free, max_iter=CANDIDATE_MAX_ITER,
                                weights=Weights(pp_sigma_px=pp_prior_sigma_px(data=data)), check_cancel=check_cancel)
    else:
        # One round with the warm candidate's weights and outliers: every candidate is then scored on the same
        # correspondences, and the chosen one rejects its own outliers when it is settled.
        result = fit_full_model(data=data, layout=layout, x0=x0, free=free, rounds=1, weights=warm.weights,
                                corr_keep=warm.corr_keep, max_iter=CANDIDATE_MAX_ITER, check_cancel=check_cancel)
    pp = None
    if FITS_PP[kind]:
        pp = check_principal_point(result=result, data=data)
        if pp["fix"]:
            fixed = {**fixed, "pp_u_px": pp["reason"], "pp_v_px": pp["reason"]}
            x1 = result.x.copy()
            x1[[layout.idx["pp_u_px"], layout.idx["pp_v_px"]]] = data.centre_px
            result = fit_full_model(data=data, layout=layout, x0=x1, rounds=1, weights=result.weights,
                                    free=free_mask(layout=layout, n_params=len(x1), fixed=fixed),
                                    corr_keep=result.corr_keep, max_iter=CANDIDATE_MAX_ITER,
                                    check_cancel=check_cancel)
    return _Candidate(result, fixed, pp)


def _settle(*, cand: _Candidate, data: FitData, check_cancel=None) -> tuple[FitResult, dict, FitData]:
    """Hold at zero what the data cannot tell from zero and at their bounds what left them; refit.

    Returns the settled fit, the reasons for what was held, and the data as finally fitted (an axis whose
    start play reached the bound is fitted as if the capture had stated that start direction).
    """
    first, layout = cand.result, cand.result.layout
    held: dict[str, tuple[float, str]] = {}
    result, start = first, list(data.start_dir)
    for attempt in range(3):
        taken = {**cand.fixed, **held}
        new = weak_parameters(result=first, fixed=taken) if attempt == 0 else {}
        new |= bound_violations(result=result, fixed={**taken, **new})
        new |= play_without_backlash(fixed={**taken, **new}, idx=layout.idx)
        for col, (side, reason) in play_out_of_bounds(result=result, fixed={**taken, **new}).items():
            start[col] = side
            new[f"start_play_{'xy'[col]}_um"] = (0.0, reason)
        # A candidate scored on another's outlier set refits once on its own, even with nothing to hold.
        own_outliers = attempt == 0 and bool(np.any(first.next_corr_keep != first.corr_keep))
        if not new and not own_outliers:
            break
        held |= new
        data = replace(data, start_dir=(start[0], start[1]))
        x1 = result.x.copy()
        for name, (value, _) in held.items():
            x1[layout.idx[name]] = value
        result = fit_full_model(data=data, layout=layout, x0=x1, rounds=1, weights=first.weights,
                                free=free_mask(layout=layout, n_params=len(x1), fixed={**cand.fixed, **held}),
                                corr_keep=first.next_corr_keep, check_cancel=check_cancel)
    return result, {name: reason for name, (_, reason) in held.items()}, data


def fit_rig_model(*, data: FitData, J0: np.ndarray, check_cancel: Callable[[], None] | None = None) -> FullModel:
    """Fit the full model: every lens-model candidate, the choice by cross-validation, then bounds and zeros.

    RigCal's full rig model (docs/full-model.md; no paper equation): camera map J, lens model, per-direction
    stage scale errors, backlash, squareness and repeatability, fitted jointly by nonlinear least squares over
    the correspondences of every overlap and the ruler's lines, with the true stage positions as unknowns.

    Parameters
    ----------
    data : FitData
        The stacked observations of one capture: commands (N, 2) µm, correspondences (K, 2) px in distorted
        pixels with their frame indices (K,), ruler-line points (L, 2) px with frame (L,) and family (L,),
        the ruler pitch in µm (or None and the nominal µm per px).
    J0 : (2, 2) ndarray
        Starting camera map, px per µm (the coarse map of the seed pairs).
    check_cancel : callable(), optional
        Called before every solver iteration; whatever it raises stops the fit.

    Returns
    -------
    FullModel
        J (px per µm), the chosen LensModel, StageErrors, repeatability σ (µm); `values` and `uncertainties`
        (standard, from the Jacobian) keyed by parameter name with units, what was held at zero or at a bound
        and why, what the capture cannot determine, the lens-model selection and warnings.

    Raises
    ------
    Nothing of its own: what the data cannot determine is held (and said so in `fixed`, `not_determined`),
    not refused; calibrate_grid refuses a capture whose pairs cannot determine the camera map.
    """
    unmeasured = find_unmeasured(commands_um=data.commands_um, start_dir=data.start_dir)
    validate = count_pairs(data=data) >= MIN_PAIRS
    fitted, scores = {}, {}

    def keep(kind: str, cand: _Candidate) -> None:
        # Score a candidate as soon as it is fitted and drop its Jacobian: the five candidates' Jacobians held
        # together were a calibration's peak memory (docs/limits.md, "Calibration memory").
        if validate:
            scores[kind] = cross_validate(result=cand.result, data=data)
        fitted[kind] = replace(cand, result=replace(cand.result, jac=None, f=None))

    # The polynomial first: it holds every field up to third order, so it converges fast and starts the rest.
    keep("polynomial", _fit_candidate(kind="polynomial", data=data, J0=J0, unmeasured=unmeasured, warm=None,
                                      check_cancel=check_cancel))
    for kind in LENS_KINDS:
        if kind not in fitted:
            keep(kind, _fit_candidate(kind=kind, data=data, J0=J0, unmeasured=unmeasured,
                                      warm=fitted["polynomial"].result, check_cancel=check_cancel))
    candidates = {kind: fitted[kind] for kind in LENS_KINDS}
    scores = {kind: scores[kind] for kind in LENS_KINDS if kind in scores}
    n_params = {k: int(c.result.free[c.result.layout.lens].sum()
                       + c.result.free[[c.result.layout.idx["pp_u_px"], c.result.layout.idx["pp_v_px"]]].sum())
                for k, c in candidates.items()}
    if validate:
        far = {k for k, c in candidates.items() if c.pp is not None and c.pp.get("far")}
        chosen, selection = choose_lens_model(scores=scores, n_params=n_params, implausible=far)
    else:
        chosen, selection = "radial", {"chosen": "radial", "method": "none",
                                       "rule": f"fewer than {MIN_PAIRS} frame pairs: no cross-validation; radial"}
    selection["fit_rms_px"] = {k: c.result.rms["corr_px"] for k, c in candidates.items()}
    selection["converged"] = {k: c.result.rms["converged"] for k, c in candidates.items()}
    cand = candidates[chosen]
    final, held, settled_data = _settle(cand=cand, data=data, check_cancel=check_cancel)
    summary = summarise_fit(data=settled_data, final=final, first=cand.result, fixed={**cand.fixed, **held},
                            unmeasured=unmeasured, pp=candidates["radial"].pp, selection=selection, held=held,
                            stated_start_dir=data.start_dir)
    return FullModel(**summary)


def _axis_needs(travel: float, prev: int, axis: str) -> list[str]:
    if travel == 0:
        return []
    direction = 1 if travel > 0 else -1
    names = [f"scale_{axis}{'p' if direction > 0 else 'm'}"]
    if prev != direction:
        names.append(f"backlash_{axis}_um")
    return names


def compensation_warnings(*, model: FullModel, travel_x: float, travel_y: float, prev_dir_x: int,
                          prev_dir_y: int) -> list[dict]:
    """Return warnings for a compensated move that relies on parameters the capture did not determine, or on
    a backlash held at zero whose estimate exceeded the repeatability (the set's `backlash_not_resolved`)."""
    needed = _axis_needs(travel_x, prev_dir_x, "x") + _axis_needs(travel_y, prev_dir_y, "y")
    out = []
    missing = [n for n in needed if n in model.not_determined]
    if missing:
        reasons = "; ".join(f"{n}: {model.not_determined[n]}" for n in missing)
        out.append({"code": "parameter_not_determined", "level": "warning", "parameters": missing,
                    "message": f"this move depends on {', '.join(missing)}, which the calibration capture did not "
                               f"determine ({reasons}); it is compensated as if they were zero"})
    for w in model.warnings:
        name = f"backlash_{w.get('figures', {}).get('axis')}_um"
        if w["code"] == "backlash_not_resolved" and name in needed:
            out.append({"code": "backlash_not_resolved", "level": "warning", "parameters": [name],
                        "message": f"this move reverses {w['figures']['axis']}, whose backlash is held at zero "
                                   f"(estimated {w['figures']['estimate_um']:.2g} ± {w['figures']['u_um']:.2g} µm): "
                                   f"it may miss by about that much"})
    return out


def full_command_for_displacement(*, model: FullModel, dx_um: float, dy_um: float, prev_dir_x: int = 0,
                                  prev_dir_y: int = 0) -> tuple[float, float, int, int]:
    """Return the stage command (µm) and new directions that move the stage truly by (dx, dy) in the lab."""
    return command_for_displacement(dx_um=dx_um, dy_um=dy_um, errors=model.stage, prev_dir_x=prev_dir_x,
                                    prev_dir_y=prev_dir_y)


def lab_displacement_for_click(*, model: FullModel, u_px: float, v_px: float) -> np.ndarray:
    """Return the lab displacement (µm) that brings the sample point seen at (u, v) to the image centre."""
    centre = np.array([(model.width_px - 1) / 2.0, (model.height_px - 1) / 2.0])
    ideal = undistort_points(points_px=np.array([[u_px, v_px], centre]), distortion=model.distortion)
    return np.linalg.solve(model.J, ideal[1] - ideal[0])


def full_command_for_click(*, model: FullModel, u_px: float, v_px: float, prev_dir_x: int = 0,
                           prev_dir_y: int = 0) -> tuple[float, float, int, int]:
    """Return the command that brings the sample point seen at (u, v) to the image centre."""
    d_lab = lab_displacement_for_click(model=model, u_px=u_px, v_px=v_px)
    return full_command_for_displacement(model=model, dx_um=float(d_lab[0]), dy_um=float(d_lab[1]),
                                         prev_dir_x=prev_dir_x, prev_dir_y=prev_dir_y)


def axis_travels(*, model: FullModel, dx_um: float, dy_um: float) -> tuple[float, float]:
    """Return the true axis travels (µm) a lab displacement needs (through the squareness)."""
    g = model.stage.squareness_rad
    ay = dy_um / math.cos(g)
    return dx_um + ay * math.sin(g), ay
