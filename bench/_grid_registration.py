"""The grid benchmark's registration comparison: the pipeline's tracks and SIFT against cv2.phaseCorrelate."""

import time

import cv2
import numpy as np

from _sim import distorted_overlap_shift_px, ideal_shift_px, track_errors_px, undistort_px

from rigcal.calibration.grid.overlaps import estimate_flat_field, normalise_frame, track_correspondences
from rigcal.calibration.grid.keypoint_registration import register_pair


def registration_comparison(*, cap, cal, optics, features_s_per_frame: float, pitch_um: float) -> dict:
    """Compare consecutive pairs' shifts: pipeline tracks, its SIFT registration, cv2.phaseCorrelate."""
    n = len(cap.images)
    by_pair = {(p.i, p.j): p for p in cal.pairs}
    flat = estimate_flat_field(images=cap.images)
    norm = [normalise_frame(image=img, flat=flat) for img in cap.images]
    window = cv2.createHanningWindow((optics.width_px, optics.height_px), cv2.CV_32F)
    e_track_mean, e_track_all, e_sift_i, e_sift_d, e_pc_i, e_pc_d = [], [], [], [], [], []
    e_pcu_i, e_pcu_d = [], []
    wrap = np.array([[a * optics.width_px, b * optics.height_px] for a in (-1, 0, 1) for b in (-1, 0, 1)], float)
    t_reg, t_track, t_pc, missing = [], [], [], 0
    for k in range(n - 1):
        li, lj = cap.true_lab_um[k], cap.true_lab_um[k + 1]
        ideal = ideal_shift_px(optics=optics, lab_i_um=li, lab_j_um=lj)
        dist = distorted_overlap_shift_px(optics=optics, lab_i_um=li, lab_j_um=lj)
        t0 = time.perf_counter()
        a, b = cap.images[k].astype(np.float32), cap.images[k + 1].astype(np.float32)
        (pcx, pcy), _ = cv2.phaseCorrelate(a, b, window)
        t_pc.append(time.perf_counter() - t0)
        e_pc_i.append(np.array([pcx, pcy]) - ideal)
        e_pc_d.append(np.array([pcx, pcy]) - dist)
        # The DFT shift is only known modulo the frame size, and a half-field step sits at ±W/2: take the
        # branch nearest the pipeline's coarse prediction J0·Δcommand (what its gated SIFT uses too).
        prior = cal.J0_px_per_um @ (cap.positions_um[k + 1] - cap.positions_um[k])
        cands = np.array([pcx, pcy]) + wrap
        pcu = cands[np.argmin(np.linalg.norm(cands - prior, axis=1))]
        e_pcu_i.append(pcu - ideal)
        e_pcu_d.append(pcu - dist)
        t0 = time.perf_counter()
        reg = register_pair(features_a=cal.features[k], features_b=cal.features[k + 1])
        t_reg.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        if reg.ok:
            track_correspondences(image_a=norm[k], image_b=norm[k + 1], shift_px=np.array([reg.dx_px, reg.dy_px]))
        t_track.append(time.perf_counter() - t0)
        p = by_pair.get((k, k + 1))
        if p is None or not len(p.tracks_i_px):
            missing += 1
            continue
        r = p.registration
        e_sift_i.append(np.array([r.dx_px, r.dy_px]) - ideal)
        e_sift_d.append(np.array([r.dx_px, r.dy_px]) - dist)
        ui = undistort_px(uv_px=p.tracks_i_px, optics=optics)
        uj = undistort_px(uv_px=p.tracks_j_px, optics=optics)
        e_track_mean.append((uj - ui).mean(axis=0) - ideal)
        e_track_all.append(track_errors_px(optics=optics, pts_i_px=p.tracks_i_px, pts_j_px=p.tracks_j_px,
                                           lab_i_um=li, lab_j_um=lj))

    def rms(e):
        e = np.asarray(e).reshape(-1, 2)
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))) if len(e) else float("nan")

    def gross(e, tol=2.0):
        return int(np.sum(np.linalg.norm(np.asarray(e).reshape(-1, 2), axis=1) > tol))

    pc_d = np.asarray(e_pc_d)
    pc_ok = pc_d[np.linalg.norm(pc_d, axis=1) <= 2.0]
    pcu_d = np.asarray(e_pcu_d)
    out = {"pairs": n - 1, "missing": missing, "track_mean": rms(e_track_mean), "track_each": rms(np.vstack(e_track_all)),
           "sift_ideal": rms(e_sift_i), "sift_dist": rms(e_sift_d), "pc_ideal": rms(e_pc_i), "pc_dist": rms(e_pc_d),
           "pc_dist_ok": rms(pc_ok), "pc_gross": gross(e_pc_d), "sift_gross": gross(e_sift_d),
           "pcu_ideal": rms(e_pcu_i), "pcu_dist": rms(e_pcu_d), "pcu_gross": gross(e_pcu_d),
           "pcu_dist_ok": rms(pcu_d[np.linalg.norm(pcu_d, axis=1) <= 2.0]),
           "pcu_gross_px": [round(float(v), 1) for v in np.linalg.norm(pcu_d, axis=1) if v > 2.0],
           "t_feat": features_s_per_frame, "t_reg": float(np.median(t_reg)), "t_track": float(np.median(t_track)),
           "t_pc": float(np.median(t_pc))}
    out["pitch_px"] = pitch_um / optics.um_per_px
    out["t_sift_pair"] = out["t_feat"] + out["t_reg"]
    out["t_pipe_pair"] = out["t_sift_pair"] + out["t_track"]
    return out


def print_registration(r: dict) -> None:
    print(f"  registration of the {r['pairs']} consecutive pairs ({r['missing']} missing from the pipeline); "
          f"RMS of the Euclidean error, px:")
    print(f"    pipeline sub-pixel tracks, mean shift undistorted with the true optics vs J·ΔP: {r['track_mean']:.4f}"
          f"   (each track vs its true position: {r['track_each']:.4f})")
    print(f"    pipeline SIFT+RANSAC (registration.dx/dy) vs J·ΔP: {r['sift_ideal']:.4f}; vs the true mean "
          f"distorted overlap shift: {r['sift_dist']:.4f}; gross (>2 px): {r['sift_gross']}")
    print(f"    cv2.phaseCorrelate (float32, Hanning) as returned, vs J·ΔP: {r['pc_ideal']:.4f}; vs the mean distorted "
          f"overlap shift: {r['pc_dist']:.4f}; gross (>2 px): {r['pc_gross']}; RMS without the gross: "
          f"{r['pc_dist_ok']:.4f}")
    print(f"    cv2.phaseCorrelate unwrapped (± W, H branch nearest J0·Δcommand), vs J·ΔP: {r['pcu_ideal']:.4f}; vs the "
          f"mean distorted overlap shift: {r['pcu_dist']:.4f}; gross (>2 px): {r['pcu_gross']}"
          + (f" of |e| {r['pcu_gross_px']} px (ruler pitch {r['pitch_px']:.1f} px); RMS without the gross: "
             f"{r['pcu_dist_ok']:.4f}" if r["pcu_gross"] else ""))
    print(f"    ratios of RMS error vs J·ΔP: phaseCorrelate (unwrapped)/tracks {r['pcu_ideal'] / r['track_mean']:.0f}×, "
          f"SIFT/tracks {r['sift_ideal'] / r['track_mean']:.0f}×; vs the overlap shift: phaseCorrelate (unwrapped)/SIFT "
          f"{r['pcu_dist'] / r['sift_dist']:.2f}× (without its gross errors "
          f"{r['pcu_dist_ok'] / r['sift_dist']:.2f}×)")
    print(f"    time per pair (median, this process): phaseCorrelate {1e3 * r['t_pc']:.1f} ms; SIFT = features "
          f"{1e3 * r['t_feat']:.0f} ms/frame (amortised, worker) + match {1e3 * r['t_reg']:.1f} ms = "
          f"{1e3 * r['t_sift_pair']:.0f} ms; pipeline = SIFT + tracks {1e3 * r['t_track']:.1f} ms = "
          f"{1e3 * r['t_pipe_pair']:.0f} ms; ratios SIFT/phaseCorrelate {r['t_sift_pair'] / r['t_pc']:.1f}×, "
          f"pipeline/phaseCorrelate {r['t_pipe_pair'] / r['t_pc']:.1f}×")
