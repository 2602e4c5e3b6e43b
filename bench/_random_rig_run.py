"""One random rig of bench/random_rigs.py: draw, capture, calibrate as the calibration job does, paired trials.

Benchmark scaffolding (docs/bench-random-rigs.md gives the method); it returns JSON-able figures.
"""

import ast
import dataclasses
import functools
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from _capture_oracle import capture_oracle_command, fit_capture_stage, model_lab_displacement_um
from _sim import (ROOT, StageState, capture_plan, check_replay, click_residual_um, none_command_for_click,
                  oracle_command_for_click, place_stage_at, true_lab_displacement_um)

from rigcal.calibration.grid.full_model import full_command_for_displacement, lab_displacement_for_click
from rigcal.calibration.grid.pipeline import calibrate_grid
from rigcal.calibration.grid.serialize import full_model_from_dict, full_model_to_dict
from rigcal.calibration.grid.stage_model import lab_from_axes
from rigcal.devices.simulated.random_rig import distortion_kind, draw_random_capture, draw_random_truth, stage_model
from rigcal.devices.simulated.rig import build_virtual_rig
from rigcal.jobs.compensator import Compensator
from rigcal.jobs.procedures.calibration import _start_dir
from rigcal.sequences.plans import make_paper_plan, make_reversal_plan
from tests.sequences.oracle import axis_travel_um

# full_camera: the set's camera and lens with the capture oracle's stage; full_stage: the true camera with the
# set's stage. Diagnostics only: on a rig without a ruler the set's J and stage scales share one scale, so each
# alone can be off where the pair is right.
MODELS = ("none", "full", "capture", "oracle", "full_camera", "full_stage")
TRIAL_EDGE_UM = 12000.0  # trial starts stay this far inside the travel, so that every approach is legal


def draw_start(*, seed: int) -> bool:
    """Return whether the capture approaches its start (take-up, start stated) or starts where the stage stands."""
    return bool(np.random.default_rng([seed, 0x74616B65]).random() < 0.5)


def capture_rig(*, seed: int, plan: str, render: bool = True) -> dict:
    """Build rig `seed`, capture `plan` through the rendered rig; return the rig, capture and the capture's meta.

    render=False makes the same moves without frames (for a capture whose calibration is cached).
    """
    truth = draw_random_truth(seed=seed)
    draw = draw_random_capture(seed=seed, truth=truth, plan=plan)
    takeup = draw_start(seed=seed)
    rig = build_virtual_rig(truth=truth, seed=seed)
    kwargs = draw.plan_kwargs()
    if not takeup:  # a capture that starts where the stage stands, its play as the truth's start state says
        kwargs["takeup_um"] = 0.0
        place_stage_at(stage=rig.stage, x_um=draw.x0_um, y_um=draw.y0_um)
    make = make_paper_plan if plan == "paper" else make_reversal_plan
    cap = capture_plan(rig=rig, plan=make(**kwargs), render=render)
    # What the capture job records (jobs/procedures/capture.py): the rig's nominal scale, its ruler, the start.
    meta = {"nominal_um_per_px": rig.nominal_um_per_px, "ruler_pitch_um": rig.ruler_pitch_um,
            "start_dir": {"x": 1, "y": 1} if takeup else None}
    return {"truth": truth, "draw": draw, "takeup": takeup, "rig": rig, "cap": cap, "meta": meta}


def calibrate_like_the_job(*, cap, meta: dict) -> dict:
    """Run calibrate_grid with what the calibration job passes; return the set as the job stores it (JSON)."""
    load0 = os.getloadavg()[0]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    with threadpool_limits(limits=1, user_api="blas"):  # as jobs/procedures/calibration.py runs it
        cal = calibrate_grid(images=cap.images, positions_um=cap.positions_um,
                             nominal_um_per_px=float(meta["nominal_um_per_px"]), ruler_pitch_um=meta.get("ruler_pitch_um"),
                             start_dir=_start_dir(meta), frame_names=[f"frame_{k:03d}.png" for k in range(len(cap.images))])
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    stored = json.loads(json.dumps(full_model_to_dict(model=cal.full) | {"timings_s": cal.timings_s,
                                                                          "registration": cal.registration}))
    return {"stored": stored, "wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0]}


def compensator_for(*, stored: dict, meta: dict) -> Compensator:
    """Read a stored set back as the API does (jobs/compensator.py)."""
    return Compensator(set_id=0, capture_id=0, full=full_model_from_dict(data=stored), paper=None,
                       paper_error="not fitted here", nominal_um_per_px=meta["nominal_um_per_px"])


def _code_of(path: Path) -> str:
    """Return a module's syntax tree without docstrings (comments are not in it): its code, not its prose."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


@functools.cache
def source_hash(root: Path = ROOT / "backend" / "rigcal") -> str:
    """Return a short hash of the backend code a cached calibration depends on, as it was when the run began.

    All of backend/rigcal (the calibration, the simulator and the plans, wherever a restructure puts them), as
    syntax trees: a change of a docstring or a comment, which others make all the time, does not recalibrate.
    """
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode() + _code_of(path).encode())
    return h.hexdigest()[:12]


def cached_calibration(*, seed: int, plan: str, cache_dir: Path | None, capture) -> dict | None:
    """Return the cached calibration of this capture, if the code and the capture's true positions are the same."""
    if cache_dir is None:
        return None
    path = cache_dir / f"{seed}-{plan}-{source_hash()}.json"
    if not path.exists():
        return None
    got = json.loads(path.read_text())
    if capture is not None and not np.allclose(got["true_lab_um"], capture.true_lab_um, rtol=0, atol=1e-9):
        raise RuntimeError(f"{path.name}: the replayed capture is not the cached one")
    return got


def store_calibration(*, seed: int, plan: str, cache_dir: Path | None, capture, result: dict) -> None:
    """Cache a calibration (the stored set, timings, or the refusal) beside the capture's true positions."""
    if cache_dir is not None:
        cache_dir.mkdir(parents=True, exist_ok=True)
        path = cache_dir / f"{seed}-{plan}-{source_hash()}.json"
        path.write_text(json.dumps(result | {"true_lab_um": capture.true_lab_um.tolist()}))


def _true_move_um(*, truth, command, position, dirs) -> np.ndarray:
    """Return the noise-free lab displacement the virtual stage makes for a command (the simulator's forward)."""
    s = truth.stage
    ax = axis_travel_um(stage=s, axis="x", command_um=command[0], q_um=position[0], prev_dir=dirs[0])
    ay = axis_travel_um(stage=s, axis="y", command_um=command[1], q_um=position[1], prev_dir=dirs[1])
    return lab_from_axes(ax_um=ax, ay_um=ay, squareness_rad=math.radians(s.squareness_deg))


def click_trials(*, rig, cap, comp, capfit, n_trials: int, seed: int) -> dict:
    """Paired click-to-centre trials: the same clicks, start states and noise draws for every model.

    Each trial starts at a point of the capture's commanded box, approached from a random direction; the models'
    moves start from one StageState. Beside the residual, each model's deterministic error is split into the
    camera's part (the lab move it aimed at minus the true one) and the stage's (what the noise-free stage did
    minus what it aimed at).
    """
    truth, stage, o = rig.oracle.truth, rig.stage, rig.oracle.truth.optics
    check_replay(stage=stage)
    rng = np.random.default_rng(seed)
    lo = np.maximum(cap.positions_um.min(axis=0), -TRIAL_EDGE_UM)
    hi = np.minimum(cap.positions_um.max(axis=0), TRIAL_EDGE_UM)
    out = {m: {"res": [], "cam": [], "stage": []} for m in MODELS}
    move_warnings: dict[str, int] = {}
    for _ in range(n_trials):
        u = rng.uniform(0.05 * (o.width_px - 1), 0.95 * (o.width_px - 1))
        v = rng.uniform(0.05 * (o.height_px - 1), 0.95 * (o.height_px - 1))
        target, dirs = rng.uniform(lo, hi), rng.choice([-1, 1], 2)
        pre = target - dirs * rng.uniform(20.0, 200.0, 2)
        stage.move_abs(x_um=float(pre[0]), y_um=float(pre[1]))
        stage.move_abs(x_um=float(target[0]), y_um=float(target[1]))
        pdx, pdy = stage.true_dirs()
        here = stage.position()
        position = (here.x_um, here.y_um)
        before = stage.true_lab_um().copy()
        d_true = true_lab_displacement_um(optics=o, u_px=u, v_px=v)
        snap = StageState(stage)
        for model in MODELS:
            snap.restore(stage)
            aimed = d_true
            if model == "none":
                cmd = none_command_for_click(optics=o, nominal_um_per_px=rig.nominal_um_per_px, u_px=u, v_px=v)
            elif model == "full":
                reply = comp.click_to_center(u_px=u, v_px=v, model="full", prev_dir_x=pdx, prev_dir_y=pdy)
                cmd = (reply["command_dx_um"], reply["command_dy_um"])
                aimed = model_lab_displacement_um(errors=comp.full.stage, command_um=cmd, prev_dirs=(pdx, pdy))
                for w in reply.get("warnings", []):
                    move_warnings[w["code"]] = move_warnings.get(w["code"], 0) + 1
            elif model == "capture":
                cmd = capture_oracle_command(fit=capfit, d_lab_um=d_true, prev_dir_x=pdx, prev_dir_y=pdy)[:2]
            elif model == "full_camera":
                aimed = lab_displacement_for_click(model=comp.full, u_px=u, v_px=v)
                cmd = capture_oracle_command(fit=capfit, d_lab_um=aimed, prev_dir_x=pdx, prev_dir_y=pdy)[:2]
            elif model == "full_stage":
                cmd = full_command_for_displacement(model=comp.full, dx_um=float(d_true[0]), dy_um=float(d_true[1]),
                                                    prev_dir_x=pdx, prev_dir_y=pdy)[:2]
                aimed = model_lab_displacement_um(errors=comp.full.stage, command_um=cmd, prev_dirs=(pdx, pdy))
            else:
                cmd = oracle_command_for_click(truth=truth, u_px=u, v_px=v, prev_dir_x=pdx, prev_dir_y=pdy,
                                               position_um=position)[:2]
            stage.move_rel(dx_um=float(cmd[0]), dy_um=float(cmd[1]))
            r = click_residual_um(optics=o, uv_px=(u, v), before_lab_um=before, after_lab_um=stage.true_lab_um())
            moved = _true_move_um(truth=truth, command=cmd, position=position, dirs=(pdx, pdy))
            out[model]["res"].append(r)
            out[model]["cam"].append(np.asarray(aimed) - d_true)
            out[model]["stage"].append(moved - np.asarray(aimed))
        snap.restore(stage)
    stats = {m: _summarise(r) for m, r in out.items()}
    return {"stats": stats, "move_warnings": move_warnings}


def _summarise(r: dict) -> dict:
    e = np.linalg.norm(np.array(r["res"]), axis=1)
    return {"median_um": float(np.median(e)), "p90_um": float(np.percentile(e, 90)), "max_um": float(e.max()),
            "within_0p2": float(np.mean(e <= 0.2)),
            "camera_median_um": float(np.median(np.linalg.norm(np.array(r["cam"]), axis=1))),
            "stage_median_um": float(np.median(np.linalg.norm(np.array(r["stage"]), axis=1)))}


def describe_rig(*, seed: int, got: dict) -> dict:
    """Return the drawn rig's parameters that the tables show."""
    t, d, cap = got["truth"], got["draw"], got["cap"]
    s = t.stage
    return {"seed": seed, "plan": d.plan, "sample": t.sample, "distortion": distortion_kind(truth=t),
            "stage_model": stage_model(truth=t), "um_per_px": t.optics.um_per_px, "theta_deg": t.optics.theta_deg,
            "flip": t.optics.flip, "size_px": [t.optics.width_px, t.optics.height_px], "overlap": d.overlap,
            "frames": len(cap.positions_um), "takeup": got["takeup"], "true_start_dir": list(s.start_dir),
            "first_frame_dirs": list(cap.start_dir), "repeat_sigma_um": s.repeat_sigma_um,
            "walk_sigma_um": s.walk_sigma_um, "backlash_um": [s.backlash_x_um, s.backlash_y_um]}


def run_rig(*, seed: int, plan: str, n_trials: int, cache_dir: Path | None = None) -> dict:
    """Draw, capture, calibrate and try one rig; return its figures (a failed calibration is a figure too).

    With cache_dir, a calibration of the same capture by the same code is read back instead of recomputed.
    """
    t0 = time.perf_counter()
    hit = cache_dir is not None and (cache_dir / f"{seed}-{plan}-{source_hash()}.json").exists()
    got = capture_rig(seed=seed, plan=plan, render=not hit)
    row = describe_rig(seed=seed, got=got) | {"capture_s": time.perf_counter() - t0, "cached": hit}
    cap, truth = got["cap"], got["truth"]
    commands = np.vstack([np.zeros(2), np.diff(cap.positions_um, axis=0)])
    capfit = fit_capture_stage(commands_um=commands, true_lab_um=cap.true_lab_um, truth=truth,
                               stated_start_dir=_start_dir(got["meta"]))
    row["capture_oracle"] = {"stage": dataclasses.asdict(capfit.errors),
                             "start_play_um": list(capfit.start_play_um), "whitened_rms": capfit.whitened_rms,
                             "position_rms_um": capfit.position_rms_um}
    c = cached_calibration(seed=seed, plan=plan, cache_dir=cache_dir, capture=cap)
    if c is None:
        try:
            c = calibrate_like_the_job(cap=cap, meta=got["meta"])
        except ValueError as exc:  # the job turns this into a 422 naming the pairs: a refusal, not a silent miss
            c = {"failed": str(exc)}
        store_calibration(seed=seed, plan=plan, cache_dir=cache_dir, capture=cap, result=c)
    if "failed" in c:
        return row | {"failed": c["failed"]}
    comp = compensator_for(stored=c["stored"], meta=got["meta"])
    row |= {k: c[k] for k in ("wall_s", "cpu_s", "load_before", "load_after")}
    row |= fitted_figures(full=comp.full, stored=c["stored"], truth=truth, cap=cap, capfit=capfit)
    t1 = time.perf_counter()
    trials = click_trials(rig=got["rig"], cap=cap, comp=comp, capfit=capfit, n_trials=n_trials,
                          seed=seed * 7919 + (plan == "reversal"))
    row |= {"trials": trials["stats"], "move_warnings": trials["move_warnings"], "n_trials": n_trials,
            "trials_s": time.perf_counter() - t1}
    return row


def fitted_figures(*, full, stored: dict, truth, cap, capfit) -> dict:
    """Return θ, scale and stage errors, registration and fit figures, and the set's warnings."""
    v = full.values
    o = truth.optics
    theta_err = (v["theta_deg"] - o.theta_deg + 180.0) % 360.0 - 180.0
    fitted_pos = np.array(full.stats["frame_positions_um"])
    true_pos = cap.true_lab_um - cap.true_lab_um[0]
    stage_err = {k: v.get(k, 0.0) - getattr(capfit.errors, k) for k in ("scale_xp", "scale_xm", "scale_yp", "scale_ym",
                                                                      "backlash_x_um", "backlash_y_um")}
    reg = stored.get("registration", {})
    return {"flip_ok": bool(v["flip"] == o.flip), "theta_err_deg": theta_err,
            "um_per_px_err_ppm": [(v["um_per_px_x"] / o.um_per_px - 1) * 1e6, (v["um_per_px_y"] / o.um_per_px - 1) * 1e6],
            "stage_err_vs_capture": stage_err,
            "squareness_err_deg": v["squareness_deg"] - math.degrees(capfit.errors.squareness_rad),
            "frame_position_rms_um": float(np.sqrt(np.mean((fitted_pos - true_pos) ** 2))),
            "pairs": [reg.get("registered"), reg.get("planned")], "rms_corr_px": full.stats.get("rms_corr_px"),
            "predicted_corr_px": full.stats.get("predicted_corr_px"),
            "scale_lens_correlation": full.stats.get("scale_lens_correlation"),
            "scale_reference": full.stats.get("scale_reference"),
            "lens": (stored.get("lens_selection") or {}).get("chosen", "radial"), "zeroed": list(full.zeroed),
            "warnings": [{"code": w["code"], "level": w["level"], "message": w["message"]}
                         for w in stored.get("warnings", [])]}
