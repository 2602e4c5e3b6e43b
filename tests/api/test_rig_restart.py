"""A controller that restarts, a busy flag that rises late, a halted move, and a move that fails on the line,
over HTTP: the real ASI driver on a pty (rig kind `virtual-asi`); the test reaches the emulator through the
rig's emulated line, and times the halt through the rig's simulated clock."""

import time

import httpx
import pytest

from rigcal.devices.simulated.emulators.base import Fault
from tests.helpers_rigs import find_stage_line, serve_asi_rig


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One server on a virtual-asi rig over a pty, shared by the module's tests (in order)."""
    with serve_asi_rig(root=tmp_path_factory.mktemp("restart")) as served:
        yield served


def _wait_for_status(client, status: str, *, timeout_s: float = 15.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rig = client.get("/api/v1/rigs/asi").json()
        if rig["status"] == status:
            return rig
        time.sleep(0.05)
    raise AssertionError(f"rig never became {status!r}: {rig}")


def test_a_power_cycle_marks_the_rig_as_needing_homing_and_refuses_moves(live):
    server, client = live
    resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 1000.0, "y_um": 500.0, "relative": True})
    assert resp.status_code == 200 and resp.json()["move"]["reached"] is True
    find_stage_line(server).emulator.power_cycle()
    rig = _wait_for_status(client, "needs_homing")  # the idle poll reads (0, 0) where nothing was sent
    assert "origin is lost" in rig["needs_homing"]
    resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 10.0, "y_um": 0.0, "relative": True})
    assert resp.status_code == 409
    assert resp.json()["error"]["code"] == "device_state" and "must be homed" in resp.json()["error"]["message"]


def test_homing_gives_the_rig_back(live):
    _server, client = live
    assert client.post("/api/v1/rigs/asi/stage/home").status_code == 200
    rig = client.get("/api/v1/rigs/asi").json()
    assert rig["status"] == "idle" and rig["needs_homing"] is None
    resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 10.0, "y_um": 0.0, "relative": True})
    assert resp.status_code == 200 and resp.json()["move"]["reached"] is True


def test_a_move_whose_busy_flag_rises_late_answers_only_at_its_target(live):
    server, client = live
    emulator = find_stage_line(server).emulator
    emulator.busy_delay_s = 0.3  # longer than this 487 µm move takes: the flag never shows busy
    try:
        start_x_um = client.get("/api/v1/rigs/asi").json()["position"]["x_um"]
        resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 487.0, "y_um": 0.0, "relative": True})
    finally:
        emulator.busy_delay_s = 0.0
    assert resp.status_code == 200
    move = resp.json()["move"]
    assert move["reached"] is True and move["position"]["x_um"] == pytest.approx(start_x_um + 487.0, abs=0.05)
    assert emulator.read_native_position("x") / 10 == pytest.approx(start_x_um + 487.0, abs=0.05)


def test_a_move_halted_by_another_client_answers_not_reached_and_where_it_stopped(live):
    server, client = live
    clock = server.state.rigs.get("asi").clock
    start_x_um = client.get("/api/v1/rigs/asi").json()["position"]["x_um"]
    halt_at_s, halts = clock.now_s() + 0.3, []

    def sleep_then_halt(seconds: float) -> None:
        # Simulated moves take no real time, so the other client's halt is sent from inside the wait.
        type(clock).sleep_s(clock, seconds)
        if not halts and clock.now_s() >= halt_at_s:
            halts.append(httpx.post(f"{server.url}/api/v1/rigs/asi/stage/halt", timeout=30).status_code)

    clock.sleep_s = sleep_then_halt
    try:
        resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 4000.0, "y_um": 0.0, "relative": True})
    finally:
        del clock.sleep_s
    assert halts == [200] and resp.status_code == 200
    move = resp.json()["move"]
    assert move["reached"] is False and move["halted"] is True
    assert start_x_um < move["position"]["x_um"] < start_x_um + 4000.0 and move["miss_um"] > 0


def test_a_move_cut_off_on_the_line_is_503_and_says_the_stage_may_have_moved(live):
    server, client = live
    find_stage_line(server).emulator.inject(Fault("disconnect_mid_move"))
    resp = client.post("/api/v1/rigs/asi/stage/move", json={"x_um": 2000.0, "y_um": 0.0, "relative": True})
    assert resp.status_code == 503
    error = resp.json()["error"]
    assert error["code"] == "device_fault" and error["may_have_moved"] is True
