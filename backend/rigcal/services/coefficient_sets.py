"""Stored coefficient sets: one with both models, the list, the registrations and fitted tile positions behind one,
and two side by side (each parameter's difference and whether it is significant: drift)."""

import numpy as np

from rigcal.calibration.grid.serialize import full_model_from_dict
from rigcal.formats.fiji import write_tile_configuration
from rigcal.reports.parameters import all_parameters, compare_parameters
from rigcal.storage import captures_repo, coefficients_repo

COVERAGE_K = 2.0
RULE = ("significant when |b − a| > k·√(u_a² + u_b²) with k = 2 (≈95 % for normal errors; the two captures "
        "are independent); null where either set gives no uncertainty")


def compare_sets(*, sessions, a_id: int, b_id: int) -> dict:
    """Return the parameters of sets a and b side by side, b − a, its uncertainty and its significance."""
    rows = []
    for set_id in (a_id, b_id):
        r = coefficients_repo.get_coefficient_set(sessions=sessions, coefficient_set_id=set_id)
        rows.append(all_parameters(full_model=r.full_model, paper_model=r.paper_model))
    return {"a": a_id, "b": b_id, "coverage_k": COVERAGE_K, "rule": RULE,
            "rows": compare_parameters(a=rows[0], b=rows[1], coverage_k=COVERAGE_K)}


def read_coefficient_set(*, sessions, coefficient_set_id: int) -> dict:
    """Return a coefficient set: both models with uncertainties, and what it belongs to."""
    r = coefficients_repo.get_coefficient_set(sessions=sessions, coefficient_set_id=coefficient_set_id)
    full = {k: v for k, v in r.full_model.items() if k != "stats"}
    full["stats"] = {k: v for k, v in r.full_model.get("stats", {}).items() if k != "frame_positions_um"}
    return {"id": r.id, "capture_id": r.capture_id, "job_id": r.job_id, "rig_id": r.rig_id, "objective": r.objective,
            "binning": r.binning, "software_version": r.software_version, "created_at": r.created_at,
            "full_model": full, "paper_model": r.paper_model.get("table", r.paper_model),
            "warnings": r.full_model.get("warnings", [])}


def list_coefficient_sets(*, sessions, rig_id: str | None = None) -> list[dict]:
    """Return the newest coefficient sets (of a rig, and those of no rig), headers only."""
    return coefficients_repo.list_coefficient_sets(sessions=sessions, rig_id=rig_id)


def read_registrations(*, sessions, coefficient_set_id: int) -> list[dict]:
    """Return the per-pair registration results behind a coefficient set."""
    return coefficients_repo.get_registrations(sessions=sessions, coefficient_set_id=coefficient_set_id)


def read_tile_configuration(*, sessions, coefficient_set_id: int) -> str:
    """Return the frames' fitted positions as a Fiji TileConfiguration.registered.txt (px, first at 0)."""
    r = coefficients_repo.get_coefficient_set(sessions=sessions, coefficient_set_id=coefficient_set_id)
    capture = captures_repo.get_capture(sessions=sessions, capture_id=r.capture_id)
    full = full_model_from_dict(data=r.full_model)
    positions = np.array(r.full_model["stats"]["frame_positions_um"])
    # Fiji places tile k at -(content shift): a sample point moves by J·ΔP in the image.
    offsets_px = -(positions - positions[0]) @ full.J.T
    return write_tile_configuration(tiles=((f.file_name, float(o[0]), float(o[1]))
                                           for f, o in zip(capture.frames, offsets_px)),
                                    origin="fitted by RigCal's full model")
