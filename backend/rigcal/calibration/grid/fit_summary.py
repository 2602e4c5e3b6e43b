"""From a settled fit to the full model's fields: values and standard uncertainties keyed by name (units in
the names), derived camera quantities by the delta method, statistics, and the warnings (fit_warnings.py)."""

import math

import numpy as np

from rigcal.calibration.grid.fit_residuals import FitData, lens_from_vector, positions_from_vector, stage_from_vector
from rigcal.calibration.grid.fit_warnings import CAMERA_KEYS, build_warnings, predicted_corr_px, scale_lens_correlation
from rigcal.calibration.grid.full_fit import FitResult


def describe_camera(*, J: np.ndarray) -> dict:
    """Return θ (deg, of the lab X travel in the image), µm per px per axis, shear and the mirror flip."""
    flip = bool(np.linalg.det(J) < 0)
    Jf = J @ np.diag([1.0, -1.0]) if flip else J
    q, r = np.linalg.qr(Jf)
    signs = np.sign(np.diag(r))
    q, r = q * signs, (r.T * signs).T
    theta = math.atan2(q[1, 0], q[0, 0])
    return {"theta_deg": math.degrees(theta), "um_per_px_x": 1.0 / r[0, 0], "um_per_px_y": 1.0 / r[1, 1],
            "shear": r[0, 1] / r[1, 1], "flip": flip}


def camera_gradient(*, x: np.ndarray) -> tuple[dict, np.ndarray]:
    """Return the camera quantities of J = x[:4] and their gradient (4 quantities × 4 elements of J)."""
    base = describe_camera(J=x[:4].reshape(2, 2))
    grad = np.zeros((len(CAMERA_KEYS), 4))
    for k in range(4):
        h = 1e-7 * max(abs(x[k]), 1e-3)
        xp = x[:4].copy()
        xp[k] += h
        d = describe_camera(J=xp.reshape(2, 2))
        grad[:, k] = [(d[key] - base[key]) / h for key in CAMERA_KEYS]
    return base, grad


def _camera_uncertainty(grad: np.ndarray, cov: np.ndarray) -> dict:
    var = np.einsum("ij,jk,ik->i", grad, cov[:4, :4], grad)
    return {key: float(np.sqrt(max(v, 0.0))) for key, v in zip(CAMERA_KEYS, var)}


def _first_move_lost_motion(data: FitData, x: np.ndarray, cov: np.ndarray, idx: dict) -> tuple[dict, dict]:
    """Return per axis the lost motion of the first move, b/2 − d₁·ς ∈ [0, b], and its u (delta method)."""
    values, uncert = {}, {}
    for col, axis in enumerate("xy"):
        moves = data.commands_um[:, col]
        if not np.any(moves != 0):
            continue
        d1 = float(np.sign(moves[np.flatnonzero(moves)[0]]))
        b_k, s_k = idx[f"backlash_{axis}_um"], idx[f"start_play_{axis}_um"]
        grad = np.zeros(len(x))
        if data.start_dir[col]:
            grad[b_k] = (1 - d1 * data.start_dir[col]) / 2
            lost = x[b_k] * grad[b_k]
        else:
            grad[b_k], grad[s_k] = 0.5, -d1
            lost = x[b_k] / 2 - d1 * x[s_k]
        name = f"first_move_lost_motion_{axis}_um"
        values[name] = float(lost)
        uncert[name] = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
    return values, uncert


def summarise_fit(*, data: FitData, final: FitResult, first: FitResult, fixed: dict, unmeasured: dict,
                  pp: dict | None, selection: dict, held: dict, stated_start_dir: tuple[int, int]) -> dict:
    """Return the FullModel fields of a settled fit; uncertainties come from the fit with every parameter free.

    Which parameters get held is decided from the data, so the refit's covariance, conditional on that
    choice, understates the scatter from capture to capture (a Monte Carlo over capture seeds showed k1 2.7×
    and scale_xp 1.4× its conditional u when k2 and backlash were held): the values come from the refit,
    their uncertainties from the fit that still had to estimate the held ones.
    """
    layout, x = final.layout, final.x
    idx = layout.idx
    std = np.sqrt(np.clip(np.diag(first.cov), 0, None))
    unmeasured = dict(unmeasured)
    for k, name in enumerate(layout.names):
        if first.free[k] and std[k] == 0.0:
            unmeasured[name] = "no observation of this capture depends on it"
    values = {name: float(x[k]) for k, name in enumerate(layout.names)}
    uncert = {name: (None if name in unmeasured else float(std[k])) for k, name in enumerate(layout.names)}
    camera, camera_grad = camera_gradient(x=x)
    values.update(camera)
    uncert.update(_camera_uncertainty(camera_grad, first.cov))
    values["squareness_deg"] = math.degrees(values["squareness_rad"])
    uncert["squareness_deg"] = None if uncert["squareness_rad"] is None else math.degrees(uncert["squareness_rad"])
    lost, lost_u = _first_move_lost_motion(data, x, first.cov, idx)
    values.update(lost)
    uncert.update(lost_u)
    noise = final.weights.noise
    values.update({"sigma_landing_um": noise.sigma_landing_um, "sigma_move_um": noise.sigma_move_um,
                   "repeat_sigma_um": math.hypot(noise.sigma_landing_um, noise.sigma_move_um)})
    uncert.update({"sigma_landing_um": noise.u_sigma_landing_um, "sigma_move_um": noise.u_sigma_move_um,
                   "repeat_sigma_um": _repeat_u(noise)})
    stage, _ = stage_from_vector(x, layout)
    n = len(data.commands_um)
    stats = {"correspondences": int(final.corr_keep.sum()), "correspondences_rejected": int((~final.corr_keep).sum()),
             "line_points": int(final.line_keep.sum()), "line_points_rejected": int((~final.line_keep).sum()),
             "frames": n, "scale_reference": "ruler" if data.has_ruler
             else "nominal_um_per_px (no ruler in view: stage errors are relative to the nominal scale)",
             "lens_model": layout.kind, "rms_corr_px": final.rms["corr_px"], "rms_line_um": final.rms["line_um"],
             "rms_stage_um": final.rms["stage_um"],
             "frame_positions_um": positions_from_vector(x, layout, n).tolist(),
             "predicted_corr_px": predicted_corr_px(data=data, final=final),
             "scale_lens_correlation": scale_lens_correlation(fit=first) if data.scale_from_nominal else None}
    # Held at zero because the data cannot tell them from zero or never saw them; the start play, held because
    # it no longer matters, is not a rig parameter and not listed.
    zeroed = sorted(k for k in set(unmeasured) | {k for k in held if values.get(k) == 0.0}
                    if not k.startswith("start_play"))
    estimates = {k: (float(first.x[idx[k]]), float(std[idx[k]])) for k in held if k in idx}
    warnings = build_warnings(data=data, final=final, pp=pp, selection=selection, unmeasured=unmeasured,
                              held=held, held_estimates=estimates, values=values, uncertainties=uncert,
                              stated_start_dir=stated_start_dir, scale_lens_r=stats["scale_lens_correlation"],
                              camera_grad=camera_grad)
    return {"j_px_per_um": tuple(float(v) for v in x[:4]), "distortion": lens_from_vector(x, layout, data),
            "stage": stage, "repeat_sigma_um": values["repeat_sigma_um"], "width_px": data.width_px,
            "height_px": data.height_px, "ruler_in_view": data.has_ruler, "values": values, "uncertainties": uncert,
            "zeroed": tuple(zeroed), "stats": stats, "not_determined": dict(unmeasured),
            "fixed": {k: v for k, v in fixed.items() if k not in unmeasured}, "lens_selection": selection,
            "warnings": tuple(warnings)}


def _repeat_u(noise) -> float | None:
    if noise.u_sigma_landing_um is None or noise.u_sigma_move_um is None:
        return None
    total = math.hypot(noise.sigma_landing_um, noise.sigma_move_um)
    if total == 0:
        return None
    return math.hypot(noise.sigma_landing_um * noise.u_sigma_landing_um,
                      noise.sigma_move_um * noise.u_sigma_move_um) / total
