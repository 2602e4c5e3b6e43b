"""Persistence of orthogonality results."""

from sqlalchemy.orm import Session, sessionmaker

from rigcal.errors import NotFoundError
from rigcal.storage.models import OrthogonalityResultRecord


def create_result(*, sessions: sessionmaker[Session], **values) -> OrthogonalityResultRecord:
    """Store one orthogonality result (its sweep, job, method, threshold, parameters and the whole result)."""
    record = OrthogonalityResultRecord(**values)
    with sessions.begin() as session:
        session.add(record)
    return record


def get_result(*, sessions: sessionmaker[Session], result_id: int) -> OrthogonalityResultRecord:
    """Return an orthogonality result or raise NotFoundError."""
    with sessions() as session:
        record = session.get(OrthogonalityResultRecord, result_id)
        if record is None:
            raise NotFoundError(f"no orthogonality result {result_id}", field="id")
        return record
