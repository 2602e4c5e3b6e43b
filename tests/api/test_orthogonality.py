"""Orthogonality through HTTP: the analysis job on an uploaded sweep against the rig's truth (both methods),
stored results with the whole analysis, transforms both ways, and refusals naming the field."""

import numpy as np

from rigcal.devices.simulated.gauge import true_angles_deg
from tests.conftest import wait_for_job
from tests.helpers_sweeps import ORTHO, PAIRS, SWEEPS, analyze, assert_near_truth, upload


def test_an_uploaded_sweep_gives_the_true_angles_and_the_result_reads_back(live, csv_text, truth):
    _, client = live
    sweep_id = upload(client, csv_text).json()["id"]
    result = analyze(client, sweep_id)
    assert_near_truth(result, true_angles_deg(truth))
    assert result["orthogonal"] is False, "1.4° to 4.3° off square, against T_abc = 0.1°"
    assert set(result["squareness"]) == set(PAIRS) and set(result["straightness_um"]) == {"X", "Y", "Z"}
    assert result["method"] == "robust" and result["threshold_deg"] == 0.1
    assert len(result["points"]) == 75
    assert {"axis", "index", "sigma_um", "eta_deg", "removed"} <= set(result["points"][0])
    stored = client.get(f"{ORTHO}/{result['id']}").json()
    assert stored["sweep_id"] == sweep_id and stored["angles_deg"] == result["angles_deg"]
    assert stored["uncertainty_deg"] == result["uncertainty_deg"] and stored["points"] == result["points"]
    assert stored["straightness_um"] == result["straightness_um"]
    paper = analyze(client, sweep_id, method="paper", threshold_deg=5.0)
    assert paper["method"] == "paper" and paper["threshold_deg"] == 5.0 and paper["id"] != result["id"]
    assert paper["orthogonal"] is True, "every angle within 5° of square"
    assert_near_truth(paper, true_angles_deg(truth))


def test_transform_round_trips_with_both_methods(live, csv_text):
    _, client = live
    result = analyze(client, upload(client, csv_text).json()["id"])
    url = f"{ORTHO}/{result['id']}/transform"
    point = {"x_um": 1200.0, "y_um": -800.0, "z_um": 2500.0}
    for method in ("paper", "exact"):
        forward = client.post(url, json={**point, "method": method})
        assert forward.status_code == 200, forward.text
        body = forward.json()
        assert body["method"] == method and body["inverse"] is False
        assert (body["from_frame"], body["to_frame"]) == ("orthogonal", "stage")
        assert {k: body[k] for k in point} == body[method] and body["input"] == point
        assert set(body["paper"]) == set(body["exact"]) == set(point)
        back = client.post(url, json={**{k: body[k] for k in point}, "method": method, "inverse": True}).json()
        assert np.allclose([back[k] for k in point], list(point.values()), atol=1e-6), (method, back)
    assert client.post(f"{ORTHO}/999999/transform", json=point).status_code == 404
    for body, field in (({"x_um": 0, "y_um": 0}, "z_um"), ({**point, "method": "affine"}, "method"),
                        ({**point, "x_um": "far"}, "x_um")):
        resp = client.post(url, json=body)
        assert resp.status_code == 422 and resp.json()["error"]["field"] == field, resp.text


def test_bad_orthogonality_requests_name_the_field(live):
    _, client = live
    resp = client.post(ORTHO, json={"sweep_id": 999999})
    assert resp.status_code == 404 and resp.json()["error"]["field"] == "sweep_id"
    for body, field in (({}, "sweep_id"), ({"sweep_id": 1, "threshold_deg": -1}, "threshold_deg"),
                        ({"sweep_id": 1, "method": "ransac"}, "method"), ({"sweep_id": 1, "extra": 1}, "extra"),
                        ({"sweep_id": 1, "bootstrap": -3}, "bootstrap")):
        resp = client.post(ORTHO, json=body)
        assert resp.status_code == 422 and resp.json()["error"]["field"] == field, (body, resp.text)
    assert client.get(f"{ORTHO}/999999").status_code == 404


def test_openapi_documents_the_sweep_and_orthogonality_routes(live):
    _, client = live
    paths = client.get("/openapi.json").json()["paths"]
    for path in (SWEEPS, f"{SWEEPS}/{{sweep_id}}", "/api/v1/rigs/{rig_id}/sweeps", ORTHO, f"{ORTHO}/simulate",
                 f"{ORTHO}/{{result_id}}", f"{ORTHO}/{{result_id}}/transform"):
        assert path in paths, path


def test_a_sweep_the_maths_refuses_fails_its_job_with_the_field(live, csv_text):
    _, client = live
    def skew(line: str) -> str:  # the Y rows also travel along x: not one axis at a time
        axis, _, y_um, rest = line.split(",", 3)
        return f"{axis},{y_um},{y_um},{rest}" if axis == "Y" else line

    sweep_id = upload(client, "\n".join(map(skew, csv_text.splitlines())) + "\n").json()["id"]
    job = wait_for_job(client, client.post(ORTHO, json={"sweep_id": sweep_id}).json()["job_id"])
    assert job["state"] == "failed" and job["finish_reason"] == "invalid_input"
    assert job["error"]["field"] == "encoder_um" and "one axis at a time" in job["error"]["message"]


def test_a_stored_result_keeps_the_whole_analysis(live, csv_text):
    _, client = live
    result = analyze(client, upload(client, csv_text).json()["id"], bootstrap=50, seed=3)
    stored = client.get(f"{ORTHO}/{result['id']}").json()
    assert {k: v for k, v in stored.items() if k in result} == result
    assert set(stored["fits"]) == {"paper", "robust"} and set(stored["fits"]["robust"]["directions"]) == {"x", "y", "z"}
    assert stored["params"] == {"threshold_deg": 0.1, "method": "robust", "gross_threshold_um": 20.0,
                                "bootstrap": 50, "seed": 3}
    assert stored["bootstrap"] is not None and stored["job_id"] and stored["software_version"]
