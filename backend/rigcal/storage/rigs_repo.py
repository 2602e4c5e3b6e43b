"""Persistence of the configured rigs (so that captures and results can name the rig they came from)."""

from sqlalchemy.orm import Session, sessionmaker

from rigcal.storage.models import RigRecord


def upsert_rigs(*, sessions: sessionmaker[Session], rigs: list[dict]) -> None:
    """Insert or update one row per configured rig (`id`, `name`, `kind`, `config`)."""
    with sessions.begin() as session:
        for rig in rigs:
            record = session.get(RigRecord, rig["id"])
            if record is None:
                session.add(RigRecord(**rig))
            else:
                record.name, record.kind, record.config = rig["name"], rig["kind"], rig.get("config", {})
