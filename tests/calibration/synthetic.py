"""Synthetic observations rendered from a known truth (no images): tracks, ruler line points, commands."""

import math

import numpy as np

from rigcal.calibration.full_fit import FitData
from rigcal.devices.clock import SimClock
from rigcal.devices.simulated.optics import camera_matrix, project_lab_to_px, unproject_px_to_lab
from rigcal.devices.simulated.rig import DEFAULT_LIMITS
from rigcal.devices.simulated.stage import VirtualStage
from rigcal.devices.simulated.truth import get_preset
from rigcal.sequences.plans import make_paper_plan


def make_synthetic_capture(*, preset: str, seed: int, track_sigma_px: float = 0.015, line_sigma_px: float = 0.02,
                           points_per_pair: int = 120, moves_per_leg: int = 10, plan=None):
    """Run a plan (default: the paper's) on a virtual stage and observe it through the true optics, plus noise."""
    truth = get_preset(preset)
    optics = truth.optics
    rng = np.random.default_rng(seed)
    stage = VirtualStage(truth=truth.stage, limits=DEFAULT_LIMITS, clock=SimClock(), seed=seed)
    step_x, step_y = optics.width_px * optics.um_per_px / 2, optics.height_px * optics.um_per_px / 2
    plan = plan or make_paper_plan(x0_um=0, y0_um=0, step_x_um=step_x, step_y_um=step_y, moves_per_leg=moves_per_leg)
    cmds, labs = [], []
    for step in plan.steps:
        here = stage.position()
        stage.move_rel(dx_um=step.x_um - here.x_um, dy_um=step.y_um - here.y_um)
        if step.snap:
            cmds.append((step.x_um, step.y_um))
            labs.append(stage.true_lab_um().copy())
    cmds, labs = np.array(cmds), np.array(labs)
    W, H = optics.width_px, optics.height_px
    J = camera_matrix(optics=optics)
    ci, cj, pi, pj = [], [], [], []
    for i in range(len(cmds)):
        for j in range(i + 1, len(cmds)):
            shift = J @ (labs[j] - labs[i])
            if (W - abs(shift[0])) * (H - abs(shift[1])) < 0.1 * W * H or abs(shift[0]) > W or abs(shift[1]) > H:
                continue
            # sample points seen in both frames: pick pixels in frame i, map through the lab to frame j
            u = rng.uniform([20, 20], [W - 20, H - 20], size=(4 * points_per_pair, 2))
            lab = unproject_px_to_lab(uv_px=u, optics=optics) - labs[i]
            uj = project_lab_to_px(lab_um=lab + labs[j], optics=optics)
            inside = np.all((uj > 20) & (uj < [W - 20, H - 20]), axis=1)
            u, uj = u[inside][:points_per_pair], uj[inside][:points_per_pair]
            ci += [i] * len(u)
            cj += [j] * len(u)
            pi.append(u + rng.normal(0, track_sigma_px, u.shape))
            pj.append(uj + rng.normal(0, track_sigma_px, uj.shape))
    lf, lp, fam = [], [], []
    pitch = 50.0
    half_fov_um = 0.55 * math.hypot(W, H) * optics.um_per_px
    for k, lab0 in enumerate(labs):
        centre = -lab0  # the sample point at the optical axis
        for family in (0, 1):
            lo, hi = centre[family] - half_fov_um, centre[family] + half_fov_um
            t = np.linspace(centre[1 - family] - half_fov_um, centre[1 - family] + half_fov_um, 24)
            for line in range(int(np.ceil(lo / pitch)), int(np.floor(hi / pitch)) + 1):
                sample = np.stack([np.full_like(t, line * pitch), t], axis=1) if family == 0 else \
                    np.stack([t, np.full_like(t, line * pitch)], axis=1)
                px = project_lab_to_px(lab_um=sample + lab0, optics=optics)
                px = px[np.all((px > 5) & (px < [W - 5, H - 5]), axis=1)]
                lf += [k] * len(px)
                fam += [family] * len(px)
                lp.append(px + rng.normal(0, line_sigma_px, px.shape))
    data = FitData(width_px=W, height_px=H, commands_um=np.vstack([np.zeros(2), np.diff(cmds, axis=0)]),
                   start_dir=(1, 1), corr_i=np.array(ci), corr_j=np.array(cj), pts_i_px=np.vstack(pi),
                   pts_j_px=np.vstack(pj), line_frame=np.array(lf), line_pts_px=np.vstack(lp),
                   line_family=np.array(fam), ruler_pitch_um=pitch)
    # a coarse initial map, as SIFT would give it: the true one rounded to 2 %
    J0 = np.round(J * 50) / 50
    return data, J0, truth


def true_values(truth) -> dict:
    """Return the truth under the full model's parameter names."""
    o, s = truth.optics, truth.stage
    return {"theta_deg": o.theta_deg, "um_per_px_x": o.um_per_px, "um_per_px_y": o.um_per_px, "shear": 0.0,
            "k1": o.k1, "k2": o.k2, "pp_u_px": (o.width_px - 1) / 2 + o.pp_offset_px[0],
            "pp_v_px": (o.height_px - 1) / 2 + o.pp_offset_px[1], "scale_xp": s.scale_xp, "scale_xm": s.scale_xm,
            "scale_yp": s.scale_yp, "scale_ym": s.scale_ym, "backlash_x_um": s.backlash_x_um,
            "backlash_y_um": s.backlash_y_um, "squareness_deg": s.squareness_deg,
            "repeat_sigma_um": s.repeat_sigma_um, "squareness_rad": math.radians(s.squareness_deg)}
