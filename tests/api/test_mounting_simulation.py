"""The mounting simulation through HTTP (POST /orthogonality/simulate): answered at once with the four keys,
bad bodies and the maths' refusals as a 422 naming the field."""

import pytest

from tests.helpers_sweeps import ORTHO, PAIRS

SIMULATION = {"gauge_block_mm": [12, 12, 12], "standoff_mm": 50, "block_rotation_deg": [2, 2, 2],
              "sensor_direction_angles_deg": {"a": [1, 89, 90], "b": [90, 0, 90], "c": [90, 90, 0]},
              "trajectory_direction_angles_deg": {"u": [0, 90, 90], "v": [90, 0, 90], "w": [90, 90, 0]},
              "points_per_axis": 25}


def test_simulate_answers_at_once_with_the_four_keys(live):
    _, client = live
    resp = client.post(f"{ORTHO}/simulate", json=SIMULATION)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    assert {"true_angles_deg", "measured_angles_deg", "delta_deg", "fitted_direction_angles_deg"} <= set(body)
    for key in ("true_angles_deg", "measured_angles_deg", "delta_deg"):
        assert set(body[key]) == set(PAIRS), key
    assert set(body["fitted_direction_angles_deg"]) == {"u", "v", "w"}
    assert body["true_angles_deg"]["xy"] == pytest.approx(90.0, abs=1e-9)
    for pair in PAIRS:
        delta = body["measured_angles_deg"][pair] - body["true_angles_deg"][pair]
        assert body["delta_deg"][pair] == pytest.approx(delta, abs=1e-9)
    assert max(abs(d) for d in body["delta_deg"].values()) > 1e-3, "a turned block and a tilted sensor A show"
    ideal = client.post(f"{ORTHO}/simulate", json={}).json()
    assert ideal["delta_deg"] == pytest.approx({p: 0.0 for p in PAIRS}, abs=1e-9)


@pytest.mark.parametrize("change, field", [
    ({"gauge_block_mm": [12, 12]}, "gauge_block_mm.2"),
    ({"gauge_block_mm": [12, "big", 12]}, "gauge_block_mm.1"),
    ({"standoff_mm": 0}, "standoff_mm"),
    ({"sensor_direction_angles_deg": {"a": [0, 90], "b": [90, 0, 90], "c": [90, 90, 0]}},
     "sensor_direction_angles_deg.a.2"),
    ({"trajectory_direction_angles_deg": {"u": [0, 90, 90], "v": [90, 0, 90], "x": [90, 90, 0]}},
     "trajectory_direction_angles_deg.x"),
    ({"points_per_axis": 1}, "points_per_axis"),
    ({"colour": "red"}, "colour"),
])
def test_simulate_bad_bodies_are_422_naming_the_field(live, change, field):
    _, client = live
    resp = client.post(f"{ORTHO}/simulate", json={**SIMULATION, **change})
    assert resp.status_code == 422, resp.text
    assert resp.json()["error"]["field"] == field


def test_simulate_turns_a_maths_refusal_into_a_422_with_its_field(live):
    _, client = live
    bad = {**SIMULATION, "sensor_direction_angles_deg": {"a": [10, 10, 10], "b": [90, 0, 90], "c": [90, 90, 0]}}
    resp = client.post(f"{ORTHO}/simulate", json=bad)
    assert resp.status_code == 422, resp.text
    assert resp.json()["error"]["field"].startswith("sensor_direction_angles_deg")
