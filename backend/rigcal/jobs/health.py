"""Liveness: version, database and rig status."""

from rigcal import __version__
from rigcal.jobs.rig_ops import describe_rig
from rigcal.storage.db import check_database


def describe_health(*, engine, rigs, runner) -> dict:
    """Return the health document; status is "ok" only if the database answers."""
    database = check_database(engine=engine)
    rig_status = [{"id": r.id, "status": describe_rig(rig=r, runner=runner)["status"]} for r in rigs.all()]
    return {"status": "ok" if database == "ok" else "degraded", "version": __version__, "database": database,
            "rigs": rig_status}
