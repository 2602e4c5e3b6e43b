"""Sweeps and their orthogonality analysis over HTTP, as the API tests use them: the routes, upload and
analysis calls, the database's row counts, and the check of a result against the rig's true angles."""

import httpx
from sqlalchemy import func, select

from rigcal.storage.models import SweepPointRecord, SweepRecord
from tests.conftest import wait_for_job

SWEEPS = "/api/v1/sweeps"
ORTHO = "/api/v1/orthogonality"
PAIRS = ("xy", "xz", "yz")
TRUE_DEG = {"xy_deg": 88.578, "xz_deg": 87.137, "yz_deg": 85.682}  # paper 001 Table 4, cases 2–4


def upload(client, text: str | bytes, *, filename: str = "sweep.csv") -> httpx.Response:
    """POST a sweep CSV as the multipart upload the page sends."""
    data = text.encode() if isinstance(text, str) else text
    return client.post(SWEEPS, files={"file": (filename, data, "text/csv")})


def stored_counts(server) -> tuple[int, int]:
    """The stored sweeps and sweep points, counted in the database (a refused upload must leave both)."""
    with server.state.sessions() as session:
        return (session.scalar(select(func.count(SweepRecord.id))),
                session.scalar(select(func.count(SweepPointRecord.id))))


def analyze(client, sweep_id: int, **body) -> dict:
    """Run the orthogonality job on a stored sweep to success; return its result."""
    resp = client.post(ORTHO, json={"sweep_id": sweep_id, **body})
    assert resp.status_code == 202, resp.text
    job = wait_for_job(client, resp.json()["job_id"])
    assert job["state"] == "succeeded", job
    return job["result"]


def assert_near_truth(result: dict, expected: dict) -> None:
    """Each angle within 4σ of the truth, σ plausible, and the angle inside its 95 % interval."""
    for pair in PAIRS:
        sigma = result["uncertainty_deg"][pair]
        assert 0 < sigma < 0.2, (pair, sigma)
        assert abs(result["angles_deg"][pair] - expected[pair]) <= 4 * sigma, (pair, result["angles_deg"], expected)
        lo, hi = result["ci95_deg"][pair]
        assert lo < result["angles_deg"][pair] < hi
