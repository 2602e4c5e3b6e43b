"""Exports of a coefficient set (profile JSON, parameter CSV, Micro-Manager block, correction tables) and the
import of a profile JSON back into a coefficient set (docs/exports.md)."""

import json

import pydantic

from rigcal import __version__
from rigcal.calibration.grid.serialize import full_model_from_dict, paper_model_from_dict
from rigcal.calibration.jsonable import to_jsonable
from rigcal.errors import ValidationError
from rigcal.formats import correction_tables, micromanager
from rigcal.formats.profile_doc import build_profile, format_parameters_csv, parse_profile
from rigcal.reports.parameters import all_parameters
from rigcal.storage import captures_repo, coefficients_repo
from rigcal.storage.models import utc_now

FORMATS = {"json": "application/json", "csv": "text/csv", "micromanager": "text/plain", "tables": "text/csv"}
CAPTURE_KEYS = ("nominal_um_per_px", "ruler_pitch_um")


def _warning_text(warning) -> str:
    # The set stores {code, level, message, figures} (docs/full-model.md); a profile and a report list text.
    return f"{warning['code']}: {warning['message']}" if isinstance(warning, dict) else str(warning)


def load_set_data(*, sessions, coefficient_set_id: int) -> dict:
    """Return a coefficient set as plain data, with its capture and both models' parameter rows."""
    r = coefficients_repo.get_coefficient_set(sessions=sessions, coefficient_set_id=coefficient_set_id)
    capture = captures_repo.get_capture(sessions=sessions, capture_id=r.capture_id)
    full = dict(r.full_model)
    full["stats"] = {k: v for k, v in full.get("stats", {}).items() if k != "frame_positions_um"}
    return {"id": r.id, "capture_id": r.capture_id, "job_id": r.job_id, "rig_id": r.rig_id, "objective": r.objective,
            "binning": r.binning, "software_version": r.software_version, "created_at": r.created_at,
            "full_model": full, "paper_model": r.paper_model, "capture": capture,
            "warnings": [_warning_text(w) for w in full.get("warnings", [])],
            "frame_positions_um": r.full_model.get("stats", {}).get("frame_positions_um", []),
            "parameters": all_parameters(full_model=full, paper_model=r.paper_model)}


def provenance_of(*, capture) -> dict:
    """Return the provenance block of a capture: ids, hashes and positions of its frames, its metadata."""
    if capture.source == "import" and "provenance" in capture.meta:
        return capture.meta["provenance"]  # an imported set keeps the provenance of the original capture
    meta = capture.meta
    return {"capture_id": capture.id, "kind": capture.kind, "source": capture.source,
            "created_at": capture.created_at.isoformat(),
            "nominal_um_per_px": meta.get("nominal_um_per_px"), "ruler_pitch_um": meta.get("ruler_pitch_um"),
            "frames": [{"index": f.index, "file": f.file_name, "sha256": f.sha256, "x_um": f.x_um, "y_um": f.y_um}
                       for f in capture.frames],
            "meta": {k: v for k, v in meta.items() if k not in CAPTURE_KEYS}}


def _header(data: dict) -> list[str]:
    return [(f"RigCal {__version__} export of coefficient set {data['id']} (rig {data['rig_id']}, objective "
             f"{data['objective'] or '-'}, binning {data['binning']}), fitted {data['created_at']:%Y-%m-%d %H:%M} UTC "
             f"with RigCal {data['software_version']}")]


def _tables(data: dict, *, rig, spacing_um: float, min_um: float | None, max_um: float | None) -> str:
    stage = data["full_model"]["stage"]
    if min_um is not None and max_um is not None:
        ranges = {"x": (min_um, max_um), "y": (min_um, max_um)}
    elif rig is not None:
        lim = rig.stage.limits.to_dict()
        ranges = {a: (lim[a]["min_um"], lim[a]["max_um"]) for a in ("x", "y")}
    else:
        raise ValidationError(f"coefficient set {data['id']}'s rig is not configured here: give min_um and max_um",
                              field="min_um")
    return correction_tables.format_tables(stage=stage, ranges_um=ranges, spacing_um=spacing_um,
                                           header=_header(data) + [f"spacing {spacing_um!r} µm"])


def export_set(*, sessions, rigs, coefficient_set_id: int, fmt: str, spacing_um: float = 100.0,
               min_um: float | None = None, max_um: float | None = None) -> tuple[str, str, str]:
    """Return (text, media type, file name) of one export format of a coefficient set."""
    if fmt not in FORMATS:
        raise ValidationError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}", field="format")
    data = load_set_data(sessions=sessions, coefficient_set_id=coefficient_set_id)
    rig = next((r for r in rigs.all() if r.id == data["rig_id"]), None)
    name = f"rigcal-set-{coefficient_set_id}"
    if fmt == "json":
        doc = to_jsonable(build_profile(set_data=data | {"rig_name": rig.name if rig else None},
                                        provenance=provenance_of(capture=data["capture"]),
                                        parameters=data["parameters"], exported_at=utc_now()))
        return json.dumps(doc, indent=1, allow_nan=False), FORMATS[fmt], f"{name}.profile.json"
    if fmt == "csv":
        return format_parameters_csv(parameters=data["parameters"], header=_header(data)), FORMATS[fmt], f"{name}.csv"
    if fmt == "micromanager":
        full = data["full_model"]
        affine = micromanager.pixel_affine(j_px_per_um=full["j_px_per_um"], stage=full["stage"],
                                           binning=data["binning"])
        preset = f"RigCal_set{coefficient_set_id}_{data['objective'] or 'objective'}".replace(",", "_").replace(" ", "_")
        text = micromanager.format_block(preset=preset, affine=affine, objective=data["objective"],
                                         header=_header(data) + [("PixelSizeAffine: a0..a5 row-major, stage µm = "
                                                                  "[[a0,a1],[a3,a4]]·(du,dv) + (a2,a5), "
                                                                  "(du,dv) from the image centre, at binning 1")])
        return text, FORMATS[fmt], f"{name}.micromanager.cfg"
    return _tables(data, rig=rig, spacing_um=spacing_um, min_um=min_um, max_um=max_um), FORMATS[fmt], f"{name}.tables.csv"


def _field_of(error: pydantic.ValidationError) -> tuple[str, str]:
    first = error.errors()[0]
    return ".".join(str(p) for p in first["loc"]), first["msg"]


def import_profile(*, sessions, data, rig_id: str | None = None) -> dict:
    """Store a `rigcal.profile/1` document as a new coefficient set (422 naming the field on bad input)."""
    try:
        doc = parse_profile(data=data)
    except pydantic.ValidationError as exc:
        field, message = _field_of(exc)
        raise ValidationError(f"not a valid rigcal.profile/1 document: {field}: {message}", field=field) from None
    stored_full = doc.models.full.stored
    try:
        full_model_from_dict(data=stored_full)
        if doc.models.paper.stored is not None:
            paper_model_from_dict(data=doc.models.paper.stored)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValidationError(f"the stored model does not rebuild: {type(exc).__name__}: {exc}",
                              field="models.full.stored") from None
    prov = data["provenance"]  # as given (validated above), so that an export of the import gives it back
    meta = {"provenance": prov, "nominal_um_per_px": prov["nominal_um_per_px"], "ruler_pitch_um": prov["ruler_pitch_um"],
            "objective": doc.objective, "binning": doc.binning, "imported_set_id": doc.coefficient_set_id}
    target_rig = rig_id if rig_id is not None else doc.rig.id
    capture = captures_repo.create_capture(sessions=sessions, kind=prov["kind"], source="import", meta=meta,
                                           rig_id=None, status="imported")
    paper = doc.models.paper.stored if doc.models.paper.stored is not None else {"error": doc.models.paper.error}
    record = coefficients_repo.create_coefficient_set(
        sessions=sessions, capture_id=capture.id, rig_id=target_rig, objective=doc.objective, binning=doc.binning,
        paper_model=paper, full_model=stored_full, registrations=[], software_version=doc.software_version,
        created_at=doc.created_at)
    return {"id": record.id, "capture_id": capture.id, "rig_id": target_rig}
