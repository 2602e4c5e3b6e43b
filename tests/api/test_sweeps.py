"""Sweeps through HTTP: CSV upload (good and bad, nothing stored on a refusal), list and read, and sweeps on
the virtual XYZ rig: checked before anything moves, back at the start, cancelled as a partial sweep."""

import time

import httpx
import pytest

from rigcal.config import Settings
from rigcal.devices.simulated.gauge import true_angles_deg
from rigcal.formats import sweep_csv
from tests.conftest import LiveServer, wait_for_job
from tests.helpers_sweeps import ORTHO, SWEEPS, analyze, assert_near_truth, stored_counts, upload

HEADER = ",".join(sweep_csv.COLUMNS)


def test_an_uploaded_sweep_is_stored_listed_and_read_back(live, csv_text):
    _, client = live
    resp = upload(client, csv_text, filename="table4.csv")
    assert resp.status_code == 201, resp.text
    created = resp.json()
    assert created == {"id": created["id"], "points": 75}
    listed = {s["id"]: s for s in client.get(SWEEPS).json()}
    assert listed[created["id"]] | {"created_at": None, "id": None} == {
        "id": None, "source": "import", "status": "complete", "rig_id": None, "job_id": None, "points": 75,
        "created_at": None, "job_state": None, "job_reason": None, "job_message": None}
    sweep = client.get(f"{SWEEPS}/{created['id']}").json()
    assert sweep["points_per_axis"] == {"X": 25, "Y": 25, "Z": 25}
    assert sweep["meta"]["import"]["filename"] == "table4.csv" and len(sweep["meta"]["import"]["sha256"]) == 64
    first = sweep["points"][0]
    assert first["index"] == 0 and first["axis"] == "X" and first["x_um"] == -5000.0
    assert client.get(f"{SWEEPS}/999999").json()["error"]["field"] == "sweep_id"


BAD_CSVS = [  # (name, text, line, field)
    ("wrong header", "axis,x,y,z,u,v,w\nX,0,0,0,0,0,0\n", 1, "x_um"),
    ("bad axis", HEADER + "\nX,0,0,0,0,0,0\nW,0,0,0,0,0,0\n", 3, "axis"),
    ("non-numeric cell", HEADER + "\nX,0,0,0,0,0,0\nX,1,0,0,0,oops,0\n", 3, "v_um"),
    ("missing column", HEADER + "\nX,0,0,0,0,0,0\nY,0,0,0,0,0\n", 3, "w_um"),
    ("empty", "", 1, "file"),
]


@pytest.mark.parametrize("name, text, line, field", BAD_CSVS, ids=[b[0] for b in BAD_CSVS])
def test_a_bad_csv_is_422_naming_file_line_and_field_and_nothing_is_stored(live, csv_text, name, text, line,
                                                                           field):
    server, client = live
    before = stored_counts(server)
    # the bad row goes after 75 good ones, so that a half-stored sweep would show
    body = text if name in ("wrong header", "empty") else csv_text + text.split("\n", 1)[1]
    resp = upload(client, body, filename="bad.csv")
    assert resp.status_code == 422, resp.text
    error = resp.json()["error"]
    expected_line = line if name in ("wrong header", "empty") else line + 75
    assert (error["code"], error["file"], error["line"], error["field"]) == ("invalid_input", "bad.csv",
                                                                              expected_line, field)
    assert error["message"]
    assert stored_counts(server) == before


def test_too_few_points_per_axis_and_over_size_uploads_are_refused(live, csv_text, monkeypatch):
    server, client = live
    before = stored_counts(server)
    only_xy = "\n".join(line for line in csv_text.splitlines() if not line.startswith("Z,"))
    resp = upload(client, only_xy)
    assert resp.status_code == 422 and resp.json()["error"]["field"] == "axis"
    assert "axis Z has 0 point(s)" in resp.json()["error"]["message"]
    monkeypatch.setattr(sweep_csv, "MAX_SWEEP_BYTES", 1000)
    resp = upload(client, csv_text)
    assert resp.status_code == 413 and resp.json()["error"]["code"] == "sweep_too_large"
    monkeypatch.setattr(sweep_csv, "MAX_SWEEP_BYTES", 10)
    resp = upload(client, csv_text * 1000)  # over the limit even by its Content-Length
    assert resp.status_code == 413 and resp.json()["error"]["field"] == "file"
    assert stored_counts(server) == before


def test_a_rig_sweep_is_checked_before_anything_moves(live):
    _, client = live
    url = "/api/v1/rigs/virtual-xyz/sweeps"
    resp = client.post(url, json={"span_um": 20000})
    assert resp.status_code == 422
    error = resp.json()["error"]
    assert error["code"] == "outside_travel_limits" and error["field"] == "points[0].x_um"
    assert "-10000" in error["message"]
    assert client.get("/api/v1/rigs/virtual-xyz").json()["position"] == {"x_um": 0.0, "y_um": 0.0, "z_um": 0.0}
    resp = client.post("/api/v1/rigs/virtual/sweeps", json={})
    assert resp.status_code == 409 and resp.json()["error"]["field"] == "rig_id"
    assert "A, B, C" in resp.json()["error"]["message"]
    assert client.post("/api/v1/rigs/nope/sweeps", json={}).status_code == 404
    for body, field in (({"points_per_axis": 2}, "points_per_axis"), ({"span_um": 0}, "span_um"),
                        ({"dwell_s": -1}, "dwell_s"), ({"speed": 1}, "speed")):
        resp = client.post(url, json=body)
        assert resp.status_code == 422 and resp.json()["error"]["field"] == field, (body, resp.text)


def test_a_sweep_on_the_virtual_xyz_rig_gives_the_rigs_angles(live):
    server, client = live
    rig = server.state.rigs.get("virtual-xyz")
    start = client.get("/api/v1/rigs/virtual-xyz").json()["position"]
    resp = client.post("/api/v1/rigs/virtual-xyz/sweeps", json={"points_per_axis": 25, "span_um": 10000,
                                                                "dwell_s": 0.2})
    assert resp.status_code == 202, resp.text
    job = wait_for_job(client, resp.json()["job_id"])
    assert job["state"] == "succeeded" and job["progress"] == 1.0, job
    sweep = client.get(f"{SWEEPS}/{job['result']['sweep_id']}").json()
    assert job["result"]["points"] == 75 == len(sweep["points"])
    assert (sweep["status"], sweep["source"], sweep["rig_id"], sweep["job_id"]) == (
        "complete", "sequence", "virtual-xyz", job["id"])
    assert [p["axis"] for p in sweep["points"]] == ["X"] * 25 + ["Y"] * 25 + ["Z"] * 25
    xs = [p["x_um"] for p in sweep["points"][:25]]
    assert xs[0] == -5000.0 and xs[-1] == 5000.0 and xs == sorted(xs)
    assert client.get("/api/v1/rigs/virtual-xyz").json()["position"] == start, "back where it started"
    assert_near_truth(analyze(client, sweep["id"]), true_angles_deg(rig.oracle.truth))


def test_a_cancelled_sweep_keeps_its_points_as_a_partial_sweep(tmp_path):
    server = LiveServer(Settings(data_dir=tmp_path / "data", virtual_time_scale=0.05)).start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            job_id = client.post("/api/v1/rigs/virtual-xyz/sweeps", json={"dwell_s": 1.0}).json()["job_id"]
            deadline = time.monotonic() + 30
            while client.get(f"/api/v1/jobs/{job_id}").json()["progress"] < 0.1 and time.monotonic() < deadline:
                time.sleep(0.02)
            running = client.get(f"/api/v1/jobs/{job_id}").json()["result"]["sweep_id"]
            resp = client.post(ORTHO, json={"sweep_id": running})
            assert resp.status_code == 409 and resp.json()["error"]["field"] == "sweep_id", "still being recorded"
            assert client.post(f"/api/v1/jobs/{job_id}/cancel").status_code == 200
            job = wait_for_job(client, job_id)
            assert job["state"] == "cancelled" and job["finish_reason"] == "cancel_requested"
            sweep = client.get(f"{SWEEPS}/{job['result']['sweep_id']}").json()
            assert sweep["status"] == "partial"
            listed = next(s for s in client.get(SWEEPS).json() if s["id"] == sweep["id"])
            assert (listed["job_state"], listed["job_reason"]) == ("cancelled", "cancel_requested")
            assert 0 < len(sweep["points"]) == job["result"]["points"] < 75
            assert [p["index"] for p in sweep["points"]] == list(range(len(sweep["points"])))
            resp = client.post(ORTHO, json={"sweep_id": sweep["id"]})
            assert resp.status_code == 422 and resp.json()["error"]["field"] == "sweep_id", "no Z points yet"
    finally:
        server.stop()
