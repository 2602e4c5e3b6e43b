"""Persistence of captures and their frames."""

from sqlalchemy.orm import Session, selectinload, sessionmaker

from rigcal.errors import NotFoundError
from rigcal.storage.models import CaptureRecord, FrameRecord


def create_capture(*, sessions: sessionmaker[Session], kind: str, source: str, meta: dict,
                   rig_id: str | None = None, job_id: str | None = None, status: str = "running") -> CaptureRecord:
    """Store a new capture (frames are added one by one)."""
    capture = CaptureRecord(kind=kind, source=source, meta=meta, rig_id=rig_id, job_id=job_id, status=status)
    with sessions.begin() as session:
        session.add(capture)
    return capture


def add_frame(*, sessions: sessionmaker[Session], capture_id: int, **values) -> FrameRecord:
    """Store one frame record of a capture."""
    frame = FrameRecord(capture_id=capture_id, **values)
    with sessions.begin() as session:
        session.add(frame)
    return frame


def set_capture_status(*, sessions: sessionmaker[Session], capture_id: int, status: str) -> None:
    """Mark a capture complete, partial or failed."""
    with sessions.begin() as session:
        session.get(CaptureRecord, capture_id).status = status


def get_capture(*, sessions: sessionmaker[Session], capture_id: int) -> CaptureRecord:
    """Return a capture with its frames, or raise NotFoundError."""
    with sessions() as session:
        capture = session.get(CaptureRecord, capture_id, options=[selectinload(CaptureRecord.frames)])
        if capture is None:
            raise NotFoundError(f"no capture {capture_id}", field="capture_id")
        return capture
