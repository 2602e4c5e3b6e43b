"""The calibration job: fit both models on a stored capture and store a coefficient set."""

import threading

import numpy as np
from threadpoolctl import threadpool_limits

from rigcal import __version__
from rigcal.calibration.grid.paper.model import fit_paper_model
from rigcal.calibration.grid.pipeline import calibrate_grid
from rigcal.calibration.grid.serialize import full_model_to_dict, paper_model_to_dict
from rigcal.errors import ValidationError
from rigcal.jobs.procedure import JobContext, Procedure
from rigcal.storage import captures_repo, coefficients_repo, jobs_repo
from rigcal.storage.framestore import StoredFrames

_START_LOCK = threading.Lock()
OVERLAY_POINTS = 200  # inlier matches kept per pair for the stitching overlay


def _start_dir(meta: dict) -> tuple[int, int]:
    start = meta.get("start_dir") or {}
    if isinstance(start, dict):
        return int(start.get("x", 0) or 0), int(start.get("y", 0) or 0)
    return 0, 0


def _pair_theta_deg(*, shift: tuple[float, float], command: np.ndarray) -> float | None:
    # Eq. 11's θ = arctan(dy/dx) is defined for pairs a pure X move apart; other pairs have none.
    if command[1] != 0 or command[0] == 0 or not np.isfinite(shift[0]) or shift[0] == 0:
        return None
    return float(np.degrees(np.arctan(shift[1] / shift[0])))


def registrations_to_list(*, calibration, positions_um: np.ndarray) -> list[dict]:
    """Return the per-pair results (offset, prior, NCC, tracks kept for the overlay)."""
    out = []
    for p in calibration.pairs:
        r = p.registration
        # evenly spaced inliers, so that the overlay shows the whole overlap
        keep = np.unique(np.linspace(0, len(r.points_a_px) - 1, min(OVERLAY_POINTS, len(r.points_a_px))).astype(int))
        out.append({"i": p.i, "j": p.j, "dx_px": r.dx_px, "dy_px": r.dy_px, "n_matches": r.n_matches,
                    "n_inliers": r.n_inliers, "prior_dx_px": r.prior_dx_px, "prior_dy_px": r.prior_dy_px,
                    "gate_px": r.gate_px, "ncc": r.ncc, "method": r.method,
                    "theta_deg": _pair_theta_deg(shift=(r.dx_px, r.dy_px), command=positions_um[p.j] - positions_um[p.i]),
                    "points_i_px": r.points_a_px[keep].round(3).tolist(),
                    "points_j_px": r.points_b_px[keep].round(3).tolist(), "n_tracks": len(p.tracks_i_px)})
    return out


class CalibrationProcedure(Procedure):
    """Step 0 opens the frames, step 1 fits the full model, step 2 the paper model, step 3 stores.

    The frames are decoded from the frame store when a step asks for one, never all at once (docs/limits.md).
    """

    kind = "calibration"
    cpu_heavy = True

    def __init__(self, *, capture_id: int) -> None:
        self.capture_id = capture_id
        self.coefficient_set_id: int | None = None

    def check(self, rig) -> None:
        """The capture must exist, have frames and a nominal µm per pixel."""
        self._capture = capture = captures_repo.get_capture(sessions=self._sessions, capture_id=self.capture_id)
        if len(capture.frames) < 2:
            raise ValidationError(f"capture {self.capture_id} has {len(capture.frames)} frame(s); need ≥ 2",
                                  field="capture_id")
        if not capture.meta.get("nominal_um_per_px"):
            raise ValidationError(f"capture {self.capture_id} has no nominal_um_per_px", field="nominal_um_per_px")

    def bind(self, *, sessions) -> "CalibrationProcedure":
        """Give the procedure the storage it needs for its check."""
        self._sessions = sessions
        return self

    def setup(self, ctx: JobContext) -> int:
        return 4

    def step(self, ctx: JobContext, index: int) -> str:
        return [self._load, self._fit_full, self._fit_paper, self._store][index](ctx)

    def _load(self, ctx: JobContext) -> str:
        frames = self._capture.frames
        self._images = StoredFrames(store=ctx.frames, hashes=[f.sha256 for f in frames],
                                    names=[f.file_name for f in frames])
        self._images.check_present()
        self._positions = np.array([[f.x_um, f.y_um] for f in frames], dtype=float)
        self._meta = self._capture.meta
        return f"opened {len(frames)} frames"

    def _fit_full(self, ctx: JobContext) -> str:
        def progress(fraction: float, message: str) -> None:
            ctx.check_cancel()
            ctx.report(0.25 + 0.5 * fraction, message)

        try:
            # One BLAS thread: the fit's products are small, and OpenBLAS threads that contend with the frame
            # workers (or a busy machine) made the fit 5× slower.
            with threadpool_limits(limits=1, user_api="blas"):
                self._cal = calibrate_grid(images=self._images, positions_um=self._positions,
                                           nominal_um_per_px=float(self._meta["nominal_um_per_px"]),
                                           ruler_pitch_um=self._meta.get("ruler_pitch_um"),
                                           start_dir=_start_dir(self._meta), progress=progress,
                                           frame_names=[f.file_name for f in self._capture.frames],
                                           check_cancel=ctx.check_cancel)
        except ValueError as exc:
            raise ValidationError(f"capture {self.capture_id} cannot be calibrated: {exc}",
                                  field="capture_id") from None
        return "full model fitted"

    def _fit_paper(self, ctx: JobContext) -> str:
        self._paper = None
        self._paper_error = None
        if not self._meta.get("ruler_pitch_um"):
            self._paper_error = "the paper model needs a ruler (ruler_pitch_um)"
            return "paper model skipped: no ruler"
        try:
            self._paper = fit_paper_model(
                images=self._images, positions_um=self._positions,
                nominal_um_per_px=float(self._meta["nominal_um_per_px"]),
                ruler_pitch_um=float(self._meta["ruler_pitch_um"]), features=list(self._cal.features) or None,
                camera_pixel_um=self._meta.get("camera_pixel_um"),
                objective_magnification=self._meta.get("objective_magnification"), check_cancel=ctx.check_cancel)
        except ValueError as exc:
            self._paper_error = str(exc)
            return f"paper model failed: {exc}"
        return "paper model fitted"

    def _store(self, ctx: JobContext) -> str:
        paper = paper_model_to_dict(model=self._paper) if self._paper is not None else {"error": self._paper_error}
        full = full_model_to_dict(model=self._cal.full) | {"timings_s": self._cal.timings_s,
                                                            "registration": self._cal.registration}
        record = coefficients_repo.create_coefficient_set(
            sessions=ctx.sessions, capture_id=self.capture_id, job_id=ctx.job_id, rig_id=self._capture.rig_id,
            objective=self._meta.get("objective"), binning=int(self._meta.get("binning") or 1),
            paper_model=paper, full_model=full, registrations=registrations_to_list(calibration=self._cal, positions_um=self._positions),
            software_version=__version__)
        self.coefficient_set_id = record.id
        return f"stored coefficient set {record.id}"

    def result(self, ctx: JobContext) -> dict:
        return {"coefficient_set_id": self.coefficient_set_id, "capture_id": self.capture_id}


class StoredCalibration(Procedure):
    """A calibration already computed with the same plan by this version: the job hands back the stored set."""

    kind = "calibration"

    def __init__(self, *, capture_id: int, coefficient_set_id: int) -> None:
        self.capture_id = capture_id
        self.coefficient_set_id = coefficient_set_id

    def setup(self, ctx: JobContext) -> int:
        return 0

    def step(self, ctx: JobContext, index: int) -> str:
        raise AssertionError("a stored calibration has no steps")

    def result(self, ctx: JobContext) -> dict:
        return {"coefficient_set_id": self.coefficient_set_id, "capture_id": self.capture_id, "reused": True}


def start_calibration(*, runner, sessions, capture_id: int, reuse: bool = True) -> str:
    """Start the calibration job and return its id; with reuse, an identical job running or stored is reused."""
    plan = {"capture_id": capture_id}
    with _START_LOCK:  # two clicks at once must not both miss each other's job
        return _start_or_reuse(runner=runner, sessions=sessions, capture_id=capture_id, plan=plan, reuse=reuse)


def _start_or_reuse(*, runner, sessions, capture_id: int, plan: dict, reuse: bool) -> str:
    if reuse:
        if (active := jobs_repo.find_active_job(sessions=sessions, kind=CalibrationProcedure.kind, plan=plan)):
            return active
        stored = coefficients_repo.find_set_of_plan(sessions=sessions, capture_id=capture_id, plan=plan,
                                                    software_version=__version__)
        if stored is not None:
            reused = StoredCalibration(capture_id=capture_id, coefficient_set_id=stored)
            return runner.submit(procedure=reused, plan={**plan, "reused_coefficient_set_id": stored}).id
    procedure = CalibrationProcedure(capture_id=capture_id).bind(sessions=sessions)
    return runner.submit(procedure=procedure, plan=plan).id
