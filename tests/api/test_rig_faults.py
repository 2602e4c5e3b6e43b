"""Faults over HTTP: the ASI emulator behind a virtual-asi rig loses its cable mid-capture.

The server runs the real ASI driver on a pseudo-terminal (rig file kind `virtual-asi`); the test reaches
the emulator through the rig's emulated line, which is the only test hook.
"""

import time

import pytest

from rigcal.devices.simulated.emulators.base import Fault
from tests.conftest import wait_for_job
from tests.helpers_rigs import find_stage_line, serve_asi_rig


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One server on a virtual-asi rig over a pty, shared by the module's tests (in order)."""
    with serve_asi_rig(root=tmp_path_factory.mktemp("faults")) as served:
        yield served


def _names_the_cut(message: str) -> bool:
    # Which call meets the dead pty first decides the words: a read (pyserial) or a write (EIO).
    return "device disconnected" in message or "Input/output error" in message


def _wait_for_frames(client, job_id: str, *, at_least: int, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/api/v1/jobs/{job_id}").json()
        if (job.get("result") or {}).get("frames", 0) >= at_least or job["state"] not in ("queued", "running"):
            return
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} did not reach {at_least} frames")


def test_reconnect_is_409_while_a_job_holds_the_rig(live):
    _server, client = live
    job_id = client.post("/api/v1/rigs/asi/capture-sequences", json={"plan": "paper"}).json()["job_id"]
    resp = client.post("/api/v1/rigs/asi/reconnect")
    assert resp.status_code == 409 and resp.json()["error"]["code"] == "rig_busy"
    client.post("/api/v1/rigs/asi/stage/halt")
    assert wait_for_job(client, job_id)["state"] == "cancelled"


def test_a_stage_lost_mid_capture_fails_the_job_keeps_its_frames_and_faults_the_rig(live):
    server, client = live
    job_id = client.post("/api/v1/rigs/asi/capture-sequences", json={"plan": "paper"}).json()["job_id"]
    _wait_for_frames(client, job_id, at_least=3)
    find_stage_line(server).emulator.inject(Fault("disconnect_mid_move"))
    job = wait_for_job(client, job_id)
    assert job["state"] == "failed" and job["finish_reason"] == "device_fault"
    assert job["message"].startswith("stage 'asi-stage' failed: ") and _names_the_cut(job["message"]), job["message"]
    assert job["error"]["code"] == "device_fault"
    kept = job["result"]["frames"]
    assert 3 <= kept < 41
    capture = client.get(f"/api/v1/captures/{job['result']['capture_id']}").json()
    assert capture["status"] == "partial" and len(capture["frames"]) == kept
    rig = client.get("/api/v1/rigs/asi").json()
    assert rig["status"] == "faulted" and rig["position"] is None
    assert rig["faults"] == [{"device": "asi-stage", "kind": "stage", "message": rig["faults"][0]["message"]}]
    assert _names_the_cut(rig["faults"][0]["message"])
    resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 10.0, "y_um": 0.0, "relative": True})
    assert resp.status_code == 409 and resp.json()["error"]["code"] == "device_state"


def test_a_reconnect_that_fails_again_keeps_the_fault_with_its_new_message(live):
    _server, client = live
    before = client.get("/api/v1/rigs/asi").json()["faults"][0]["message"]
    resp = client.post("/api/v1/rigs/asi/reconnect")  # the cable is still out
    assert resp.status_code == 503
    error = resp.json()["error"]
    assert error["code"] == "device_fault" and "reconnect failed" in error["message"]
    assert "stage 'asi-stage'" in error["message"]
    rig = client.get("/api/v1/rigs/asi").json()
    assert rig["status"] == "faulted"
    assert rig["faults"][0]["message"] != before and "reconnect failed" in rig["faults"][0]["message"]


def test_reconnect_clears_the_fault_and_a_second_capture_succeeds(live):
    server, client = live
    find_stage_line(server).plug_in()
    resp = client.post("/api/v1/rigs/asi/reconnect")
    assert resp.status_code == 200, resp.text
    rig = resp.json()
    assert rig["status"] == "idle" and rig["faults"] == [] and rig["position"] is not None
    plan = {"plan": "serpentine", "columns": 3, "rows": 2}  # short: this proves the rig works again
    job = wait_for_job(client, client.post("/api/v1/rigs/asi/capture-sequences", json=plan).json()["job_id"])
    assert job["state"] == "succeeded" and job["result"]["frames"] == 6
