"""Job lifecycle through HTTP: a real capture sequence, SSE progress, cancel, 409, interrupted at start-up."""

import json

import httpx

from rigcal.storage import captures_repo, jobs_repo
from tests.conftest import LiveServer, poll_until, wait_for_job

SMALL = {"plan": "serpentine", "columns": 2, "rows": 2}


def test_paper_plan_capture_runs_to_completion_and_stores_41_frames(client, server):
    resp = client.post("/api/v1/rigs/virtual/capture-sequences", json={"plan": "paper"})
    assert resp.status_code == 202
    job = wait_for_job(client, resp.json()["job_id"])
    assert job["state"] == "succeeded" and job["finish_reason"] == "completed" and job["progress"] == 1.0
    capture = captures_repo.get_capture(sessions=server.state.sessions, capture_id=job["result"]["capture_id"])
    assert job["result"]["frames"] == 41 == len(capture.frames)
    assert capture.status == "complete"
    xs = [f.x_um for f in capture.frames]
    assert xs[:3] == [0.0, 300.0, 600.0] and max(xs) == 3000.0, "half-width steps of 300 µm at 0.5 µm/px"
    image = server.state.frames.get_image(sha256=capture.frames[5].sha256)
    assert image.shape == (900, 1200)


def test_events_stream_progress_then_end(client):
    job_id = client.post("/api/v1/rigs/virtual/capture-sequences", json=SMALL).json()["job_id"]
    events = []
    with client.stream("GET", f"/api/v1/jobs/{job_id}/events") as stream:
        name = None
        for line in stream.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                events.append((name, json.loads(line[6:])))
    assert events[-1][0] == "end" and events[-1][1]["state"] == "succeeded"
    progress = [body["progress"] for name, body in events if name == "progress"]
    assert progress == sorted(progress) and len(progress) >= 2


def test_second_job_on_the_same_rig_is_409(client):
    first = client.post("/api/v1/rigs/virtual/capture-sequences", json={"plan": "paper"}).json()["job_id"]
    resp = client.post("/api/v1/rigs/virtual/capture-sequences", json=SMALL)
    assert resp.status_code == 409 and resp.json()["error"]["code"] == "rig_busy"
    move = client.post("/api/v1/rigs/virtual/stage/move", json={"x_um": 0, "y_um": 0})
    assert move.status_code == 409
    client.post(f"/api/v1/jobs/{first}/cancel")
    wait_for_job(client, first)


def test_cancel_takes_effect_at_the_next_step_and_keeps_the_frames(client, server):
    job_id = client.post("/api/v1/rigs/virtual/capture-sequences", json={"plan": "paper"}).json()["job_id"]
    poll_until(lambda: client.get(f"/api/v1/jobs/{job_id}").json(), lambda job: job["progress"] >= 0.1,
               timeout_s=60.0, interval_s=0.01, what=f"job {job_id} reaching 10 %")
    assert client.post(f"/api/v1/jobs/{job_id}/cancel").status_code == 200
    job = wait_for_job(client, job_id)
    assert job["state"] == "cancelled" and job["finish_reason"] == "cancel_requested"
    capture = captures_repo.get_capture(sessions=server.state.sessions, capture_id=job["result"]["capture_id"])
    assert capture.status == "partial"
    assert 0 < len(capture.frames) == job["result"]["frames"] < 41
    listed = next(c for c in client.get("/api/v1/captures").json() if c["id"] == capture.id)
    assert (listed["status"], listed["job_id"], listed["job_state"], listed["job_reason"]) == (
        "partial", job_id, "cancelled", "cancel_requested"), "the list says why the capture is partial"
    assert client.post(f"/api/v1/jobs/{job_id}/cancel").status_code == 409, "already finished"
    assert client.get("/api/v1/rigs/virtual").json()["status"] == "idle"


def test_halt_cancels_the_running_job(client):
    job_id = client.post("/api/v1/rigs/virtual/capture-sequences", json={"plan": "paper"}).json()["job_id"]
    client.post("/api/v1/rigs/virtual/stage/halt")
    assert wait_for_job(client, job_id)["state"] == "cancelled"


def test_plan_outside_the_limits_is_422_naming_the_first_position_and_nothing_runs(client, server):
    resp = client.post("/api/v1/rigs/virtual/capture-sequences", json={"plan": "paper", "x0_um": 10000.0})
    assert resp.status_code == 422
    error = resp.json()["error"]
    assert error["field"] == "steps[10].x_um" and "12700" in error["message"]
    assert client.get("/api/v1/rigs/virtual").json()["position"]["x_um"] == 0.0


def test_unknown_job_is_404(client):
    assert client.get("/api/v1/jobs/not-a-job").status_code == 404
    assert client.post("/api/v1/jobs/not-a-job/cancel").status_code == 404
    events = client.get("/api/v1/jobs/not-a-job/events")
    assert events.status_code == 404 and events.json()["error"]["field"] == "job_id", events.text


def test_jobs_left_running_are_interrupted_at_start_up_and_their_frames_kept(settings):
    first = LiveServer(settings).start()
    job = jobs_repo.create_job(sessions=first.state.sessions, kind="capture", rig_id="virtual", plan={})
    jobs_repo.update_job(sessions=first.state.sessions, job_id=job.id, state="running")
    capture = captures_repo.create_capture(sessions=first.state.sessions, kind="grid", source="sequence",
                                           meta={}, job_id=job.id)
    captures_repo.add_frame(sessions=first.state.sessions, capture_id=capture.id, index=0, sha256="0" * 64,
                            file_name="frame_000.png", width_px=1200, height_px=900, bit_depth=8,
                            x_um=0.0, y_um=0.0)
    first.stop()
    second = LiveServer(settings).start()
    try:
        body = httpx.get(f"{second.url}/api/v1/jobs/{job.id}").json()
        assert body["state"] == "interrupted" and body["finish_reason"] == "server_restart"
        kept = captures_repo.get_capture(sessions=second.state.sessions, capture_id=capture.id)
        assert len(kept.frames) == 1
        listed = next(c for c in httpx.get(f"{second.url}/api/v1/captures").json() if c["id"] == capture.id)
        assert listed["job_state"] == "interrupted" and "server stopped" in listed["job_message"]
    finally:
        second.stop()
