"""The grid benchmark's checks of the reported uncertainties: a bootstrap over pairs (and line frames) and a
Monte Carlo over capture seeds."""

import dataclasses
import time
from pathlib import Path

import numpy as np

from _grid_report import fmt
from _grid_worker import calibrate_in_subprocess
from _sim import capture_plan, make_plan, true_values

from rigcal.calibration.grid import pipeline as grid_pipeline
from rigcal.calibration.grid.full_fit import FitData
from rigcal.calibration.grid.full_model import fit_rig_model
from rigcal.calibration.grid.overlaps import estimate_flat_field, normalise_frame
from rigcal.calibration.grid.ruler_lines import thin_line_points
from rigcal.calibration.lines import extract_line_points
from rigcal.devices.simulated.rig import build_virtual_rig


BOOT_PARAMS = ("theta_deg", "k1", "scale_xp", "backlash_x_um")


def line_observations(*, images, nominal: float, pitch: float):
    """Recompute the ruler line points exactly as calibrate_grid does (same helpers, same thinning)."""
    flat = estimate_flat_field(images=images)
    frames, pts, fams = [], [], []
    for k, img in enumerate(images):
        try:
            lp = extract_line_points(image=normalise_frame(image=img, flat=flat), pitch_px=pitch / nominal, step_px=6.0)
        except ValueError:
            continue
        p, f = thin_line_points(lp.points_px, lp.family, 400)
        frames.append(np.full(len(f), k))
        pts.append(p)
        fams.append(f)
    return frames, pts, fams


def fit_data_like_pipeline(*, w: int, h: int, cap, pairs, lf, lp, lfam, pitch: float, nominal: float) -> FitData:
    """Build FitData exactly as calibrate_grid does (its own _fit_data, plus the nominal scale when it has one)."""
    data = grid_pipeline._fit_data(w, h, cap.positions_um, cap.start_dir, pairs, lf, lp, lfam, pitch)
    if "nominal_um_per_px" in {f.name for f in dataclasses.fields(FitData)}:
        data = dataclasses.replace(data, nominal_um_per_px=nominal)
    return data


def bootstrap(*, cap, cal, nominal: float, pitch: float, n_boot: int, seed: int, lines_too: bool) -> dict:
    """Resample the pairs (and, with lines_too, the line frames) with replacement, refit, return the spread."""
    w, h = cap.images[0].shape[1], cap.images[0].shape[0]
    lf, lp, lfam = line_observations(images=cap.images, nominal=nominal, pitch=pitch)
    pairs = list(cal.pairs)
    t0 = time.perf_counter()
    ref = fit_rig_model(data=fit_data_like_pipeline(w=w, h=h, cap=cap, pairs=pairs, lf=lf, lp=lp, lfam=lfam,
                                                    pitch=pitch, nominal=nominal), J0=cal.J0_px_per_um)
    t_ref = time.perf_counter() - t0
    same = max(abs(ref.values[k] - cal.full.values[k]) / max(cal.full.uncertainties[k], 1e-12)
               for k in BOOT_PARAMS if cal.full.uncertainties[k] > 0)
    rng = np.random.default_rng(seed)
    samples, zeroed_counts = {k: [] for k in BOOT_PARAMS}, {k: 0 for k in BOOT_PARAMS}
    times = []
    for _ in range(n_boot):
        pick = rng.integers(0, len(pairs), len(pairs))
        bp = [pairs[i] for i in pick]
        if lines_too and lf:
            lpick = rng.integers(0, len(lf), len(lf))
            blf, blp, blfam = [lf[i] for i in lpick], [lp[i] for i in lpick], [lfam[i] for i in lpick]
        else:
            blf, blp, blfam = lf, lp, lfam
        t0 = time.perf_counter()
        m = fit_rig_model(data=fit_data_like_pipeline(w=w, h=h, cap=cap, pairs=bp, lf=blf, lp=blp, lfam=blfam,
                                                      pitch=pitch, nominal=nominal), J0=cal.J0_px_per_um)
        times.append(time.perf_counter() - t0)
        for k in BOOT_PARAMS:
            samples[k].append(m.values[k])
            zeroed_counts[k] += k in m.zeroed
    return {"samples": {k: np.array(v) for k, v in samples.items()}, "zeroed": zeroed_counts, "t_ref": t_ref,
            "t_fit": float(np.median(times)) if times else float("nan"), "reproduces_sigma": same}


def print_bootstrap(*, b: dict, cal, label: str) -> None:
    print(f"  bootstrap ({label}); refit of the unresampled data reproduces the calibration within "
          f"{b['reproduces_sigma']:.2g} u; one fit {b['t_fit']:.1f} s")
    print(f"    {'parameter':14s} {'estimate':>12s} {'reported u':>11s} {'bootstrap std':>14s} {'std/u':>7s} {'zeroed':>7s}")
    for k in BOOT_PARAMS:
        s = b["samples"][k]
        u = cal.full.uncertainties[k]
        std = float(np.std(s, ddof=1)) if len(s) > 1 else float("nan")
        ratio = fmt(std / u, "7.2f") if u > 0 else "n/a"
        print(f"    {k:14s} {cal.full.values[k]:12.6g} {u:11.3g} {std:14.3g} {ratio:>7s} "
              f"{b['zeroed'][k]:3d}/{len(s)}")


def monte_carlo(*, preset: str, n: int, seed: int, workdir: Path) -> None:
    """Recapture with other seeds (new stage and image noise): scatter of the estimates against the reported u."""
    print(f"\n=== Monte Carlo over {n} capture seeds: {preset}/paper (new repeatability and image noise) " + "=" * 10)
    vals, uncs, truth_v = {k: [] for k in BOOT_PARAMS}, {k: [] for k in BOOT_PARAMS}, None
    zeroed = {k: 0 for k in BOOT_PARAMS}
    for s in range(n):
        rig = build_virtual_rig(preset=preset, seed=seed + 100 + s)
        truth_v = true_values(truth=rig.oracle.truth)
        cap = capture_plan(rig=rig, plan=make_plan(name="paper", optics=rig.oracle.truth.optics))
        w = calibrate_in_subprocess(cap=cap, nominal=rig.nominal_um_per_px, pitch=rig.camera.ruler.pitch_um,
                                    workdir=workdir, tag=f"mc{s}", trace=False)
        full = w["cal"].full
        for k in BOOT_PARAMS:
            vals[k].append(full.values[k])
            uncs[k].append(full.uncertainties[k])
            zeroed[k] += k in full.zeroed
    print(f"    {'parameter':14s} {'true':>11s} {'mean est':>12s} {'scatter std':>12s} {'mean u':>10s} "
          f"{'std/u':>7s} {'rms z':>7s} {'zeroed':>7s}")
    for k in BOOT_PARAMS:
        v, u = np.array(vals[k]), np.array(uncs[k])
        t = truth_v[k]
        std = float(np.std(v, ddof=1)) if n > 1 else float("nan")
        ok = u > 0
        rmsz = float(np.sqrt(np.mean(((v[ok] - t) / u[ok]) ** 2))) if ok.any() else float("nan")
        mu = float(np.mean(u[ok])) if ok.any() else float("nan")
        print(f"    {k:14s} {t:11.5g} {np.mean(v):12.6g} {std:12.3g} {fmt(mu, '10.3g'):>10s} "
              f"{fmt(std / mu if mu else None, '7.2f'):>7s} {fmt(rmsz, '7.2f'):>7s} {zeroed[k]:3d}/{n}")
