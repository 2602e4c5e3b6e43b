"""A session-wide server with one real calibration, shared by the profile, export and report tests (the
capture and fit take ~40 s alone, minutes on a loaded machine: they run once); a server of a module's own; the
sweep of paper 001's Table 4 rig."""

import httpx
import pytest

from rigcal.config import Settings
from rigcal.devices.simulated.gauge import VirtualGaugeRig, gauge_truth_from_angles, simulate_sweep, sweep_to_csv
from tests.conftest import LiveServer, wait_for_job
from tests.helpers_sweeps import TRUE_DEG


@pytest.fixture(scope="session")
def calibrated(tmp_path_factory):
    """(server, client, coefficient_set_id, capture_id) after a paper-plan capture and its calibration."""
    # The paper's `typical` rig: these tests compare with its figures (0.50 µm/px, no backlash to compensate).
    live = LiveServer(Settings(data_dir=tmp_path_factory.mktemp("profiles") / "data",
                               virtual_preset="typical")).start()
    with httpx.Client(base_url=live.url, timeout=120) as client:
        job = wait_for_job(client, client.post("/api/v1/rigs/virtual/capture-sequences",
                                               json={"plan": "paper"}).json()["job_id"])
        capture_id = job["result"]["capture_id"]
        cal = wait_for_job(client, client.post("/api/v1/calibrations", json={"capture_id": capture_id}).json()["job_id"],
                           timeout_s=900)
        assert cal["state"] == "succeeded", cal
        yield live, client, cal["result"]["coefficient_set_id"], capture_id
    live.stop()


def run_validation(client, path: str, body: dict) -> dict:
    """Run one validation test on the virtual rig to its end and return the stored run."""
    resp = client.post(f"/api/v1/rigs/virtual/{path}", json=body)
    assert resp.status_code == 202, resp.text
    job = wait_for_job(client, resp.json()["job_id"], timeout_s=600)
    assert job["state"] == "succeeded", job
    return client.get(f"/api/v1/validation-runs/{job['result']['run_id']}").json()


@pytest.fixture(scope="session")
def validated(calibrated):
    """The calibrated server with one small run of each kind on its set: {kind: run}."""
    _, client, set_id, _ = calibrated
    runs = {"single_shot_batch": run_validation(client, "single-shot-batch", {
                "coefficient_set_id": set_id, "models": ["none", "paper", "full"], "trials": 6, "seed": 3}),
            "cumulative": run_validation(client, "cumulative-test", {
                "coefficient_set_id": set_id, "model": "full", "classes": [1, 2], "groups": 2}),
            "iso230": run_validation(client, "iso230-test", {
                "coefficient_set_id": set_id, "model": "full", "axis": "x", "targets": 3, "runs": 2,
                "span_um": 3000, "overrun_um": 100, "seed": 1})}
    return runs


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """(server, client): a server of the requesting module's own, shared by its tests that need no fresh database."""
    server = LiveServer(Settings(data_dir=tmp_path_factory.mktemp("live") / "data")).start()
    with httpx.Client(base_url=server.url, timeout=60) as client:
        yield server, client
    server.stop()


@pytest.fixture(scope="module")
def truth():
    """The gauge rig of paper 001's Table 4, cases 2–4 (angles TRUE_DEG)."""
    return gauge_truth_from_angles(**TRUE_DEG)


@pytest.fixture(scope="module")
def csv_text(truth) -> str:
    """A seeded sweep of that rig (25 points per axis) as CSV."""
    return sweep_to_csv(simulate_sweep(rig=VirtualGaugeRig(truth=truth, seed=7)))
