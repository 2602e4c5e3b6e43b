"""The grid benchmark's paired click-to-centre trials: none, paper, full and oracle from one stage state."""

import numpy as np

from _sim import StageState, click_residual_um, none_command_for_click, oracle_command_for_click

from rigcal.calibration.grid.full_model import full_command_for_click
from rigcal.calibration.grid.paper.compensation import paper_command_for_click

MODELS = ("none", "paper", "full", "oracle")
WITHIN_UM = 0.2
START_BOX_UM = 2000.0


def click_trials(*, rig, full, paper, n_trials: int, seed: int) -> dict:
    """Paired click-to-centre trials: every model's move starts from one stage state with one noise draw."""
    truth, stage = rig.oracle.truth, rig.stage
    o = truth.optics
    W, H = o.width_px, o.height_px
    rng = np.random.default_rng(seed)
    res = {m: [] for m in MODELS if m != "paper" or paper is not None}
    for _ in range(n_trials):
        u = rng.uniform(0.05 * (W - 1), 0.95 * (W - 1))
        v = rng.uniform(0.05 * (H - 1), 0.95 * (H - 1))
        target = rng.uniform(-START_BOX_UM, START_BOX_UM, 2)
        dirs = rng.choice([-1, 1], 2)
        approach = rng.uniform(20.0, 200.0, 2)
        pre = target - dirs * approach
        stage.move_abs(x_um=float(pre[0]), y_um=float(pre[1]))
        stage.move_abs(x_um=float(target[0]), y_um=float(target[1]))
        pdx, pdy = stage.true_dirs()
        if (pdx, pdy) != (int(dirs[0]), int(dirs[1])):
            raise RuntimeError("approach direction not as planned")
        before = stage.true_lab_um().copy()
        snap = StageState(stage)
        for model, residuals in res.items():
            snap.restore(stage)
            if model == "none":
                cmd = none_command_for_click(optics=o, nominal_um_per_px=rig.nominal_um_per_px, u_px=u, v_px=v)
            elif model == "paper":
                cmd = paper_command_for_click(model=paper, u_px=u, v_px=v, width_px=W, height_px=H)
            elif model == "full":
                cmd = full_command_for_click(model=full, u_px=u, v_px=v, prev_dir_x=pdx, prev_dir_y=pdy)[:2]
            else:
                cmd = oracle_command_for_click(truth=truth, u_px=u, v_px=v, prev_dir_x=pdx, prev_dir_y=pdy)[:2]
            stage.move_rel(dx_um=float(cmd[0]), dy_um=float(cmd[1]))
            r = click_residual_um(optics=o, uv_px=(u, v), before_lab_um=before, after_lab_um=stage.true_lab_um())
            residuals.append(r)
        snap.restore(stage)
    return {m: np.array(r) for m, r in res.items()}


def summarise_trials(res: dict) -> dict:
    out = {}
    for m, r in res.items():
        e = np.linalg.norm(r, axis=1)
        out[m] = {"max": float(e.max()), "within": float(np.mean(e <= WITHIN_UM)), "median": float(np.median(e)),
                  "p95": float(np.percentile(e, 95)), "mean_dx": float(np.mean(np.abs(r[:, 0]))),
                  "mean_dy": float(np.mean(np.abs(r[:, 1]))), "n": len(e)}
    return out


def print_trials(stats: dict) -> None:
    print(f"    {'model':7s} {'n':>4s} {'max µm':>9s} {'≤0.2 µm':>8s} {'median µm':>10s} {'p95 µm':>8s} "
          f"{'mean|dx|':>9s} {'mean|dy|':>9s} {'median/oracle':>14s}")
    orc = stats["oracle"]["median"]
    for m, s in stats.items():
        print(f"    {m:7s} {s['n']:4d} {s['max']:9.4f} {100 * s['within']:7.1f}% {s['median']:10.4f} {s['p95']:8.4f} "
              f"{s['mean_dx']:9.4f} {s['mean_dy']:9.4f} {s['median'] / orc:14.3f}")
    line = f"    ratios (median): full/oracle {stats['full']['median'] / orc:.3f}"
    if "paper" in stats:
        line += f", paper/oracle {stats['paper']['median'] / orc:.3f}"
    print(line)
