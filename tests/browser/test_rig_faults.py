"""The Rig tab's fault and homing banners, against a server whose ASI emulator loses its cable or restarts.

The server runs in process (a LiveServer on a `virtual-asi` rig file) so that the test can pull and
re-plug the emulated cable; the page is the shipped frontend in Chromium.
"""

import re

import httpx
import pytest
from playwright.sync_api import Page, expect

from rigcal.devices.simulated.emulators.base import Fault
from tests.helpers_rigs import find_stage_line, start_rig_file_server

TIMEOUT_MS = 10_000


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A server on one virtual-asi rig (the ASI driver on a pty)."""
    server = start_rig_file_server(root=tmp_path_factory.mktemp("browser-faults"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def browser_context_args(live):
    """Pages of this module open the in-process server, not the shared subprocess one."""
    return {"base_url": live.url}


def test_fault_banner_names_the_device_and_reconnect_clears_it(page: Page, live):
    line = find_stage_line(live)
    page.goto("/")
    expect(page.locator("#rig-status")).to_have_text("idle", timeout=TIMEOUT_MS)
    expect(page.locator("#fault-banner")).to_be_hidden()

    line.emulator.inject(Fault("disconnect_mid_move"))
    resp = httpx.post(f"{live.url}/api/v1/rigs/asi/stage/move", json={"x_um": 500.0, "y_um": 0.0, "relative": True})
    assert resp.status_code == 503
    banner = page.locator("#fault-banner")
    expect(banner).to_be_visible(timeout=TIMEOUT_MS)
    expect(banner).to_contain_text("stage asi-stage")
    expect(banner).to_contain_text(re.compile(r"device disconnected|Input/output error"))  # the cause
    expect(page.locator("#rig-status")).to_have_text("faulted")

    page.click("#reconnect")  # the cable is still out: the server says so and the fault stays
    expect(page.locator("#message.error")).to_contain_text("reconnect failed", timeout=TIMEOUT_MS)
    expect(banner).to_contain_text("reconnect failed", timeout=TIMEOUT_MS)

    line.plug_in()
    page.click("#reconnect")
    expect(page.locator("#message")).to_contain_text("Rig reconnected.", timeout=TIMEOUT_MS)
    expect(banner).to_be_hidden()
    expect(page.locator("#rig-status")).to_have_text("idle")


def test_a_controller_restart_shows_the_homing_banner_and_home_clears_it(page: Page, live):
    line = find_stage_line(live)
    httpx.post(f"{live.url}/api/v1/rigs/asi/stage/move", json={"x_um": 500.0, "y_um": 0.0, "relative": True})
    page.goto("/")
    expect(page.locator("#homing-banner")).to_be_hidden(timeout=TIMEOUT_MS)
    line.emulator.power_cycle()
    banner = page.locator("#homing-banner")
    expect(banner).to_be_visible(timeout=TIMEOUT_MS)  # the idle poll reads the restart within 2 s
    expect(banner).to_contain_text("origin is lost")
    page.click("#home-stage")
    expect(page.locator("#message")).to_contain_text("Stage homed.", timeout=TIMEOUT_MS)
    expect(banner).to_be_hidden()
    expect(page.locator("#rig-status")).to_have_text("idle")
