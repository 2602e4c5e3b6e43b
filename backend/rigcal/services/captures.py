"""Captures in and out: import a bundle (all or nothing), list, read, serve frames, export as a bundle."""

import hashlib
import io
from pathlib import Path
from typing import BinaryIO

from sqlalchemy.orm import Session, sessionmaker

from rigcal.errors import ConflictError
from rigcal.formats import bundle_export, bundles
from rigcal.storage import captures_repo, jobs_repo
from rigcal.storage.framestore import FrameStore

HASH_CHUNK_BYTES = 1 << 20


def _limits() -> bundles.BundleLimits:
    return bundles.DEFAULT_LIMITS  # looked up at call time, so that tests can lower it


def _sha256_of(fileobj: BinaryIO) -> str:
    digest = hashlib.sha256()
    fileobj.seek(0)
    while chunk := fileobj.read(HASH_CHUNK_BYTES):
        digest.update(chunk)
    fileobj.seek(0)
    return digest.hexdigest()


def _summary(*, capture, frames: int) -> dict:
    return {"id": capture.id, "kind": capture.kind, "source": capture.source, "status": capture.status,
            "rig_id": capture.rig_id, "frames": frames, "created_at": capture.created_at}


def store_parsed_bundle(*, sessions: sessionmaker[Session], frames: FrameStore, parsed: bundles.ParsedBundle,
                        provenance: dict) -> dict:
    """Write every frame to the frame store, then the capture and all frame rows in one transaction."""
    rows = []
    for frame in parsed.frames:  # one decoded frame at a time
        rows.append(frame.to_record(sha256=frames.put_image(image=frame.image)))
    capture = captures_repo.create_capture_with_frames(
        sessions=sessions, kind=parsed.meta["kind"], source="import",
        meta={**parsed.meta, "import": {**provenance, "positions_file": parsed.positions_file,
                                        "positions_kind": parsed.positions_kind}},
        frames=rows)
    return _summary(capture=capture, frames=len(rows))


def import_bundle(*, sessions: sessionmaker[Session], frames: FrameStore, data: bytes | BinaryIO, filename: str,
                  nominal_um_per_px: float | None) -> dict:
    """Import a bundle ZIP (bytes or the spooled upload): parse and validate all of it, then store it all or nothing."""
    fileobj = io.BytesIO(data) if isinstance(data, bytes) else data
    parsed = bundles.parse_bundle_zip(data=fileobj, filename=filename, nominal_um_per_px=nominal_um_per_px,
                                      limits=_limits())
    provenance = {"layout": parsed.layout, "filename": filename, "sha256": _sha256_of(fileobj)}
    return store_parsed_bundle(sessions=sessions, frames=frames, parsed=parsed, provenance=provenance)


def import_bundle_folder(*, sessions: sessionmaker[Session], frames: FrameStore, path: Path,
                         nominal_um_per_px: float | None) -> dict:
    """Import a bundle laid out in a folder (the CLI's input), all or nothing."""
    parsed = bundles.parse_bundle_folder(path=path, nominal_um_per_px=nominal_um_per_px, limits=_limits())
    provenance = {"layout": parsed.layout, "filename": str(path)}
    return store_parsed_bundle(sessions=sessions, frames=frames, parsed=parsed, provenance=provenance)


def list_captures(*, sessions: sessionmaker[Session]) -> list[dict]:
    """Every capture, oldest first, with its number of frames."""
    pairs = captures_repo.list_captures_with_frame_counts(sessions=sessions)
    outcomes = jobs_repo.read_outcomes(sessions=sessions, job_ids=[capture.job_id for capture, _ in pairs])
    return [_summary(capture=capture, frames=count) | {"job_id": capture.job_id} | outcomes.get(capture.job_id, {})
            for capture, count in pairs]


def read_capture(*, sessions: sessionmaker[Session], capture_id: int) -> dict:
    """One capture: its meta and every frame's name, hash, positions, size and bit depth."""
    capture = captures_repo.get_capture(sessions=sessions, capture_id=capture_id)
    frame_rows = [{"sha256": f.sha256, **{name: getattr(f, name) for name in bundles.FRAME_ENTRY_FIELDS}}
                  for f in capture.frames]
    return {**_summary(capture=capture, frames=len(frame_rows)), "job_id": capture.job_id, "meta": capture.meta,
            "frames": frame_rows}


def read_frame_png(*, sessions: sessionmaker[Session], frames: FrameStore, capture_id: int, index: int) -> bytes:
    """The stored PNG of one frame of a capture."""
    frame = captures_repo.get_frame(sessions=sessions, capture_id=capture_id, index=index)
    return frames.get_bytes(sha256=frame.sha256)


def export_bundle_zip(*, sessions: sessionmaker[Session], frames: FrameStore, capture_id: int) -> bytes:
    """A capture as a bundle ZIP (capture.json, manifest.csv, PNG frames) that imports back to the same data."""
    capture = captures_repo.get_capture(sessions=sessions, capture_id=capture_id)
    if not capture.frames:
        raise ConflictError(f"capture {capture_id} has no frames to export", field="capture_id")
    exported = [bundle_export.ExportFrame(file_name=f.file_name, png=frames.get_bytes(sha256=f.sha256), x_um=f.x_um,
                                    y_um=f.y_um, z_um=f.z_um, x_meas_um=f.x_meas_um, y_meas_um=f.y_meas_um)
                for f in capture.frames]
    meta = {"kind": capture.kind, **capture.meta}
    if (capture.meta.get("import") or {}).get("positions_kind") == "tile":
        meta["positions_kind"] = "tile"  # a Fiji import's tile positions keep their sign through the manifest
    return bundle_export.write_bundle_zip(meta=meta, frames=exported)
