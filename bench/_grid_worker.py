"""The grid benchmark's worker: one capture calibrated in a fresh interpreter, for honest wall time, CPU time
and peak memory (bench/grid_calibration.py runs it with --worker)."""

import hashlib
import os
import pickle
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from _sim import ROOT

from rigcal.calibration.grid import pipeline as grid_pipeline
from rigcal.calibration.grid.paper.model import fit_paper_model

SCRIPT = Path(__file__).resolve().with_name("grid_calibration.py")


def _vm_hwm_kb() -> int | None:
    """Return this address space's peak resident set (VmHWM, kB); unlike ru_maxrss it is not inherited from
    the parent across fork/exec."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


# The grid calibration's sources, relative to backend/rigcal/calibration (the code under test).
GRID_SOURCES = ("grid/pipeline", "grid/full_fit", "grid/full_model", "grid/stage_model", "grid/radial",
                "grid/overlaps", "grid/sift", "grid/keypoint_registration", "lines", "grid/paper/model",
                "grid/paper/pairs", "grid/paper/distortion", "grid/homography")


def calibration_source_hash() -> str:
    """Return a short hash of the grid calibration's sources (the code under test may change between runs)."""
    h = hashlib.sha256()
    for path in sorted(ROOT / "backend" / "rigcal" / "calibration" / f"{name}.py" for name in GRID_SOURCES):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:10]


def run_worker(npz_path: str, out_path: str, trace: bool) -> None:
    """Calibrate one stored capture in this (fresh) process and pickle the models, timings and peaks."""
    d = np.load(npz_path)
    images = list(d["images"])
    positions, start_dir = d["positions"], tuple(int(v) for v in d["start_dir"])
    nominal, pitch = float(d["nominal"]), float(d["pitch"])
    rss_before_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm_before_kb = _vm_hwm_kb()
    if trace:
        tracemalloc.start()
        tm_base = tracemalloc.get_traced_memory()[0]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    with threadpool_limits(limits=1, user_api="blas"):  # as the calibration job runs it
        cal = grid_pipeline.calibrate_grid(images=images, positions_um=positions, nominal_um_per_px=nominal,
                                           ruler_pitch_um=pitch, start_dir=start_dir)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    rss_after_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm_kb = _vm_hwm_kb()
    tm_peak = tm_overhead = None
    if trace:
        tm_peak = tracemalloc.get_traced_memory()[1] - tm_base
        tm_overhead = tracemalloc.get_tracemalloc_memory()
        tracemalloc.stop()
    paper, paper_error, p0 = None, None, time.perf_counter()
    try:
        paper = fit_paper_model(images=images, positions_um=positions, nominal_um_per_px=nominal,
                                ruler_pitch_um=pitch, features=list(cal.features))
    except ValueError as exc:
        paper_error = str(exc)
    paper_s = time.perf_counter() - p0
    reused, reused_s = fit_paper_on_grid_registrations(cal=cal, images=images, positions=positions, nominal=nominal,
                                                       pitch=pitch)
    with open(out_path, "wb") as fh:
        pickle.dump({"cal": cal, "paper": paper, "paper_error": paper_error, "paper_s": paper_s,
                     "paper_reused": reused, "paper_reused_s": reused_s,
                     "wall_s": wall, "cpu_s": cpu, "rss_before_kb": rss_before_kb, "rss_after_kb": rss_after_kb,
                     "hwm_before_kb": hwm_before_kb, "hwm_after_kb": hwm_kb, "source_hash": calibration_source_hash(),
                     "tracemalloc_peak_b": tm_peak, "tracemalloc_overhead_b": tm_overhead, "traced": trace}, fh)


def fit_paper_on_grid_registrations(*, cal, images, positions, nominal: float, pitch: float):
    """Return the paper model fitted on the grid's registrations of consecutive pairs (phase correlation and
    sub-pixel tracks) instead of its own SIFT ones, and the seconds it took (None, s if it fails)."""
    by_pair = {(p.i, p.j): p.registration for p in cal.pairs}
    t0 = time.perf_counter()
    try:
        model = fit_paper_model(images=images, positions_um=positions, nominal_um_per_px=nominal, ruler_pitch_um=pitch,
                                features=list(cal.features),
                                registrations=[by_pair.get((k, k + 1)) for k in range(len(images) - 1)])
    except ValueError:
        model = None
    return model, time.perf_counter() - t0


def calibrate_in_subprocess(*, cap, nominal: float, pitch: float, workdir: Path, tag: str, trace: bool) -> dict:
    """Store the capture, calibrate it in a fresh interpreter (honest peak memory), return the worker's result."""
    npz, out = workdir / f"{tag}.npz", workdir / f"{tag}.pkl"
    np.savez(npz, images=np.stack(cap.images), positions=cap.positions_um, start_dir=np.array(cap.start_dir),
             nominal=nominal, pitch=pitch)
    cmd = [sys.executable, str(SCRIPT), "--worker", str(npz), str(out)]
    if not trace:
        cmd.append("--no-trace")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "backend"))
    subprocess.run(cmd, check=True, env=env)
    with open(out, "rb") as fh:
        res = pickle.load(fh)
    npz.unlink()
    out.unlink()
    return res
