"""The full rig model: initialise, fit (full_fit.py), drop what the data cannot tell from zero, derive the
camera quantities with uncertainties, and invert the model exactly for compensation."""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from rigcal.calibration.full_fit import GLOBAL_NAMES, IDX, NG, FitData, fit_full_model, _wrap
from rigcal.calibration.radial import RadialDistortion, undistort_points
from rigcal.calibration.stage_model import StageErrors, command_for_displacement

# Parameters that are zero on a perfect rig: if |value| < 2 u the data cannot tell them from zero, and they
# are fixed at zero and the model refitted, so that they add no noise to the compensation.
SHRINKABLE = ("k2", "scale_xp", "scale_xm", "scale_yp", "scale_ym", "backlash_x_um", "backlash_y_um",
              "squareness_rad")


@dataclass(frozen=True)
class FullModel:
    """The fitted full rig model; `values` and `uncertainties` are keyed by parameter name with units."""

    j_px_per_um: tuple[float, float, float, float]
    distortion: RadialDistortion
    stage: StageErrors
    repeat_sigma_um: float
    width_px: int
    height_px: int
    ruler_in_view: bool
    values: dict = field(default_factory=dict)
    uncertainties: dict = field(default_factory=dict)
    zeroed: tuple[str, ...] = ()
    stats: dict = field(default_factory=dict)

    @property
    def J(self) -> np.ndarray:
        """Return the camera map (px per µm)."""
        return np.array(self.j_px_per_um, dtype=float).reshape(2, 2)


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


def _init_ruler(data: FitData, x: np.ndarray) -> None:
    """Grid-search the ruler rotation and offset (modulo the pitch) that best explain frame 0's lines."""
    if not data.ruler_pitch_um or not len(data.line_frame):
        return
    J = x[:4].reshape(2, 2)
    centre = np.array([(data.width_px - 1) / 2.0, (data.height_px - 1) / 2.0])
    sel = data.line_frame == data.line_frame.min()
    sample = np.linalg.solve(J, (data.line_pts_px[sel] - centre).T).T
    fam = data.line_family[sel]
    best = (np.inf, 0.0, 0.0, 0.0)
    pitch = data.ruler_pitch_um
    offsets = np.arange(0.0, pitch, pitch / 200.0)
    for phi in np.radians(np.arange(-10.0, 10.001, 0.1)):
        gx = np.cos(phi) * sample[:, 0] + np.sin(phi) * sample[:, 1]
        gy = -np.sin(phi) * sample[:, 0] + np.cos(phi) * sample[:, 1]
        costs = []
        for across in (gx[fam == 0], gy[fam == 1]):
            r = _wrap(across[None, :] - offsets[:, None], pitch)
            costs.append(np.minimum(np.abs(r), 3.0).sum(axis=1))
        ix, iy = int(np.argmin(costs[0])), int(np.argmin(costs[1]))
        total = costs[0][ix] + costs[1][iy]
        if total < best[0]:
            best = (total, phi, offsets[ix], offsets[iy])
    # g = R(−φ)(s − o): the offsets found are in ruler coordinates; turn them into a lab offset.
    _, phi, gx0, gy0 = best
    x[IDX["ruler_phi_rad"]] = phi
    x[IDX["ruler_ox_um"]:IDX["ruler_oy_um"] + 1] = np.array([[np.cos(phi), -np.sin(phi)],
                                                             [np.sin(phi), np.cos(phi)]]) @ [gx0, gy0]


def _initial_vector(*, data: FitData, J0: np.ndarray) -> np.ndarray:
    n = len(data.commands_um)
    x = np.zeros(NG + 2 * (n - 1))
    x[:4] = J0.ravel()
    x[IDX["pp_u_px"]] = (data.width_px - 1) / 2.0
    x[IDX["pp_v_px"]] = (data.height_px - 1) / 2.0
    x[NG:] = np.cumsum(data.commands_um, axis=0)[1:].ravel()
    _init_ruler(data, x)
    return x


def _free_mask(*, data: FitData, n_params: int, fixed: set[str]) -> np.ndarray:
    free = np.ones(n_params, dtype=bool)
    for name in fixed:
        free[IDX[name]] = False
    if not data.ruler_pitch_um or not len(data.line_frame):
        free[IDX["ruler_phi_rad"]:IDX["ruler_oy_um"] + 1] = False
    return free


def find_unmeasured(*, commands_um: np.ndarray, start_dir: tuple[int, int]) -> set[str]:
    """Return the stage parameters a plan never exercises: a direction never moved, an axis never reversed."""
    out: set[str] = set()
    for axis, col in (("x", 0), ("y", 1)):
        c = np.asarray(commands_um, dtype=float)[:, col]
        if not np.any(c > 0):
            out.add(f"scale_{axis}p")
        if not np.any(c < 0):
            out.add(f"scale_{axis}m")
        # Backlash shows only as a difference between directions; the first frame's approach counts.
        directions = {int(np.sign(v)) for v in c if v != 0} | ({start_dir[col]} if start_dir[col] else set())
        if directions != {-1, 1}:
            out.add(f"backlash_{axis}_um")
    return out


def fit_rig_model(*, data: FitData, J0: np.ndarray) -> FullModel:
    """Fit the full model, fix at zero what the data cannot tell from zero, refit and derive."""
    x0 = _initial_vector(data=data, J0=J0)
    # Parameters the plan cannot measure at all are fixed from the start (they would only wander).
    unmeasured = find_unmeasured(commands_um=data.commands_um, start_dir=data.start_dir)
    result = fit_full_model(data=data, x0=x0, free=_free_mask(data=data, n_params=len(x0), fixed=unmeasured))
    std = np.sqrt(np.clip(np.diag(result.cov), 0, None))
    weak = {n for n in SHRINKABLE if n not in unmeasured and abs(result.x[IDX[n]]) < 2.0 * std[IDX[n]]}
    if weak:
        x1 = result.x.copy()
        for name in weak:
            x1[IDX[name]] = 0.0
        first = result
        result = fit_full_model(data=data, x0=x1, free=_free_mask(data=data, n_params=len(x0),
                                                                  fixed=weak | unmeasured),
                                rounds=1, sigmas=(result.sigma_corr_px, result.sigma_line_um, result.sigma_stage_um))
        result = replace(result, cov=_cov_before_selection(first.cov, fixed=[IDX[n] for n in weak]))
    return _assemble(data=data, result=result, zeroed=tuple(sorted(weak | unmeasured)))


def _cov_before_selection(cov: np.ndarray, *, fixed: list[int]) -> np.ndarray:
    """Return the covariance of the fit with every parameter free, the fixed ones zeroed.

    Which parameters get fixed is itself decided from the data, so the refit's covariance, conditional on
    that choice, understates the scatter from capture to capture (a Monte Carlo over capture seeds showed
    k1 2.7× and scale_xp 1.4× its conditional u when k2 and backlash were fixed). The values come from the
    refit; their uncertainties from the fit that still had to estimate the fixed ones.
    """
    out = cov.copy()
    out[fixed, :] = 0.0
    out[:, fixed] = 0.0
    return out


def _derived_with_uncertainty(x: np.ndarray, cov: np.ndarray) -> tuple[dict, dict]:
    J = x[:4].reshape(2, 2)
    base = describe_camera(J=J)
    keys = ("theta_deg", "um_per_px_x", "um_per_px_y", "shear")
    grad = np.zeros((len(keys), 4))
    for k in range(4):
        h = 1e-7 * max(abs(x[k]), 1e-3)
        xp = x[:4].copy()
        xp[k] += h
        d = describe_camera(J=xp.reshape(2, 2))
        grad[:, k] = [(d[key] - base[key]) / h for key in keys]
    var = np.einsum("ij,jk,ik->i", grad, cov[:4, :4], grad)
    return base, {key: float(np.sqrt(max(v, 0.0))) for key, v in zip(keys, var)}


def _assemble(*, data: FitData, result, zeroed: tuple[str, ...]) -> FullModel:
    x, cov = result.x, result.cov
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    values = {name: float(x[k]) for k, name in enumerate(GLOBAL_NAMES)}
    uncert = {name: float(std[k]) for k, name in enumerate(GLOBAL_NAMES)}
    camera, camera_u = _derived_with_uncertainty(x, cov)
    values.update({k: v for k, v in camera.items()})
    uncert.update(camera_u)
    values["squareness_deg"] = math.degrees(values["squareness_rad"])
    uncert["squareness_deg"] = math.degrees(uncert["squareness_rad"])
    values["repeat_sigma_um"] = result.sigma_stage_um
    n = len(data.commands_um)
    uncert["repeat_sigma_um"] = result.sigma_stage_um / math.sqrt(max(2 * (2 * n - 9), 1))
    dist = RadialDistortion(k1=values["k1"], k2=values["k2"], pp_u_px=values["pp_u_px"], pp_v_px=values["pp_v_px"],
                            r_norm_px=float(np.hypot(data.width_px, data.height_px) / 2.0))
    stage = StageErrors(*(values[n_] for n_ in GLOBAL_NAMES[8:15]))
    stats = {"correspondences": int(result.corr_keep.sum()), "correspondences_rejected": int((~result.corr_keep).sum()),
             "line_points": int(result.line_keep.sum()), "line_points_rejected": int((~result.line_keep).sum()),
             "frames": n, "scale_reference": "ruler" if data.ruler_pitch_um and len(data.line_frame)
             else "nominal_um_per_px (no ruler in view: stage errors are relative to the nominal scale)",
             "rms_corr_px": result.sigma_corr_px, "rms_line_um": result.sigma_line_um,
             "rms_stage_um": result.sigma_stage_um,
             "frame_positions_um": np.vstack([np.zeros(2), x[NG:].reshape(-1, 2)]).tolist()}
    return FullModel(j_px_per_um=tuple(float(v) for v in x[:4]), distortion=dist, stage=stage,
                     repeat_sigma_um=result.sigma_stage_um, width_px=data.width_px, height_px=data.height_px,
                     ruler_in_view=bool(data.ruler_pitch_um and len(data.line_frame)), values=values,
                     uncertainties=uncert, zeroed=zeroed, stats=stats)


def full_command_for_displacement(*, model: FullModel, dx_um: float, dy_um: float, prev_dir_x: int = 0,
                                  prev_dir_y: int = 0) -> tuple[float, float, int, int]:
    """Return the stage command (µm) and new directions that move the stage truly by (dx, dy) in the lab."""
    return command_for_displacement(dx_um=dx_um, dy_um=dy_um, errors=model.stage, prev_dir_x=prev_dir_x,
                                    prev_dir_y=prev_dir_y)


def full_command_for_click(*, model: FullModel, u_px: float, v_px: float, prev_dir_x: int = 0,
                           prev_dir_y: int = 0) -> tuple[float, float, int, int]:
    """Return the command that brings the sample point seen at (u, v) to the image centre."""
    centre = np.array([(model.width_px - 1) / 2.0, (model.height_px - 1) / 2.0])
    ideal = undistort_points(points_px=np.array([[u_px, v_px], centre]), distortion=model.distortion)
    d_lab = np.linalg.solve(model.J, ideal[1] - ideal[0])
    return full_command_for_displacement(model=model, dx_um=float(d_lab[0]), dy_um=float(d_lab[1]),
                                         prev_dir_x=prev_dir_x, prev_dir_y=prev_dir_y)
