"""Paper 000's compensation (eq. 13–17 as evidently meant; docs/paper-notes.md, decisions 12–13): θ turns an
image vector into the stage frame, fx, fy turn px into µm, and each axis' command is divided by its
direction's 1 + Δ_rel (μ of the move's quadrant). δx, δy are translations: they cancel in a relative move."""

import numpy as np

from rigcal.calibration.errors import CalibrationInputError
from rigcal.calibration.grid.paper.model import PaperModel
from rigcal.calibration.grid.paper.pairs import rotation_2d


def _camera_map(model: PaperModel) -> np.ndarray:
    """Return the paper model's J (px per lab µm): diag(fx, fy)·R(θ)·F."""
    flip = np.diag([1.0, -1.0]) if model.flip else np.eye(2)
    return np.diag([model.fx_px_per_um, model.fy_px_per_um]) @ rotation_2d(model.theta_deg) @ flip


def _undistort(model: PaperModel, pts: np.ndarray) -> np.ndarray:
    """Return eq. 3's ideal pixels under the model's k, u0, v0."""
    d = pts - np.array([model.u0_px, model.v0_px])
    return pts + model.k_per_px2 * d * np.sum(d * d, axis=-1, keepdims=True)


def paper_command_for_displacement(*, model: PaperModel, dx_um: float, dy_um: float) -> tuple[float, float]:
    """Return the stage command (µm) that truly moves the stage by (dx, dy) in the lab frame (eq. 13, 17)."""
    if not (np.isfinite(dx_um) and np.isfinite(dy_um)):
        raise CalibrationInputError(f"dx_um and dy_um must be finite, got {dx_um}, {dy_um}", field="dx_um")
    # μ of the move's quadrant: the scale of each axis in the direction it travels
    sx = 1.0 + (model.delta_xp_rel if dx_um >= 0 else model.delta_xm_rel)
    sy = 1.0 + (model.delta_yp_rel if dy_um >= 0 else model.delta_ym_rel)
    return float(dx_um / sx), float(dy_um / sy)


def paper_command_for_click(*, model: PaperModel, u_px: float, v_px: float, width_px: int,
                            height_px: int) -> tuple[float, float]:
    """Return the relative stage command (µm) that brings the sample point seen at (u, v) to the image centre."""
    if (int(width_px), int(height_px)) != (model.width_px, model.height_px):
        raise CalibrationInputError(f"the click is on a {width_px}×{height_px} px image but the model was fitted on "
                                    f"{model.width_px}×{model.height_px} px frames")
    if not (np.isfinite(u_px) and np.isfinite(v_px)):
        raise CalibrationInputError(f"u_px and v_px must be finite, got {u_px}, {v_px}", field="u_px")
    centre = np.array([(width_px - 1) / 2.0, (height_px - 1) / 2.0])
    ideal = _undistort(model, np.array([[u_px, v_px], centre]))
    lab = np.linalg.solve(_camera_map(model), ideal[1] - ideal[0])  # the sample must move by this
    return paper_command_for_displacement(model=model, dx_um=float(lab[0]), dy_um=float(lab[1]))
