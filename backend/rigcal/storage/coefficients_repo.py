"""Persistence of coefficient sets."""

from sqlalchemy.orm import Session, sessionmaker

from rigcal.errors import NotFoundError
from rigcal.storage.models import CoefficientSetRecord


def create_coefficient_set(*, sessions: sessionmaker[Session], **values) -> CoefficientSetRecord:
    """Store a coefficient set (both models, the registrations, the rig/objective/binning it belongs to)."""
    record = CoefficientSetRecord(**values)
    with sessions.begin() as session:
        session.add(record)
    return record


def get_coefficient_set(*, sessions: sessionmaker[Session], coefficient_set_id: int) -> CoefficientSetRecord:
    """Return a coefficient set or raise NotFoundError."""
    with sessions() as session:
        record = session.get(CoefficientSetRecord, coefficient_set_id)
        if record is None:
            raise NotFoundError(f"no coefficient set {coefficient_set_id}", field="coefficient_set_id")
        return record
