"""The page after a real server restart: it notices the outage, says so in plain words, and comes back by
itself when the server is up again: the header, the message, the lists and the thumbnails that failed
meanwhile; a capture that was running when the server died is labelled interrupted, with the reason.

The server is this module's own `rigcal serve` subprocess (same port and database across restarts).
"""

import json
import re
import time
import urllib.request

from playwright.sync_api import Page, expect

from tests.browser.conftest import own_server_fixtures

RIG = "virtual"
TIMEOUT_MS = 10_000
RECOVERY_MS = 15_000  # the page re-checks every second while the server is away; start-up takes seconds
THUMBS_OK_JS = """() => {
  const imgs = [...document.querySelectorAll('#capture-thumbs img')];
  return imgs.length > 0 && imgs.every((img) => img.complete && img.naturalWidth > 0)
    && !document.querySelector('#capture-thumbs img.missing');
}"""


own_server, browser_context_args = own_server_fixtures("recovery-data")


def call(base: str, method: str, path: str, body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"{base}/api/v1{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=10) as response:
        return json.load(response)


def wait_for(base: str, job_id: str, done, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while not done(job := call(base, "GET", f"/jobs/{job_id}")):
        assert time.monotonic() < deadline, job
        time.sleep(0.05)
    return job


def test_the_page_recovers_by_itself_after_a_restart(page: Page, own_server):
    created = call(own_server.base, "POST", f"/rigs/{RIG}/capture-sequences",
                   {"plan": "serpentine", "columns": 2, "rows": 1})
    capture_id = wait_for(own_server.base, created["job_id"], lambda j: j["state"] == "succeeded")["result"]["capture_id"]
    page.set_viewport_size({"width": 1366, "height": 768})
    page.goto("/")
    page.locator("#tab-capture").click()
    open_capture = page.locator(f'#capture-list tr[data-id="{capture_id}"] button')
    expect(open_capture).to_be_visible(timeout=TIMEOUT_MS)

    own_server.stop()
    health = page.locator("#app-health")
    expect(health).to_have_attribute("data-state", "offline", timeout=TIMEOUT_MS)
    expect(health).to_contain_text("server unreachable")
    open_capture.click()  # the frames are asked for while the server is away: they fail
    page.wait_for_function("document.querySelectorAll('#capture-thumbs img.missing').length === 2",
                           timeout=TIMEOUT_MS)
    page.locator("#capture-start").click()
    message = page.locator("#message")
    expect(message).to_have_class(re.compile(r"\berror\b"), timeout=TIMEOUT_MS)
    expect(message.locator(".text")).to_contain_text("The server cannot be reached")
    expect(message.locator(".code")).to_have_text("(network)")  # the technical detail, one click away

    own_server.start()
    # Nothing is clicked: the page finds the server again and repairs what the outage broke.
    expect(health).to_have_attribute("data-state", "ok", timeout=RECOVERY_MS)
    expect(message).to_be_hidden()
    page.wait_for_function(THUMBS_OK_JS, timeout=TIMEOUT_MS)
    expect(page.locator("#capture-start")).to_be_enabled()
    page.locator("#tab-rig").click()
    expect(page.locator("#rig-status")).to_have_text("idle", timeout=TIMEOUT_MS)
    page.wait_for_function("document.querySelector('#live-view').naturalWidth === 1200", timeout=TIMEOUT_MS)


def test_a_capture_running_when_the_server_dies_is_labelled_interrupted(page: Page, own_server):
    page.set_viewport_size({"width": 1366, "height": 768})
    page.goto("/")
    expect(page.locator("#app-health")).to_have_attribute("data-state", "ok", timeout=TIMEOUT_MS)
    page.locator("#tab-capture").click()
    page.locator("#capture-plan").select_option("paper")
    with page.expect_response(lambda r: r.url.endswith("/capture-sequences")) as started:
        page.locator("#capture-start").click()
    job_id = started.value.json()["job_id"]
    page.wait_for_function("Number(document.querySelector('#capture-frames').dataset.frames) >= 2",
                           timeout=60_000)
    own_server.stop(kill=True)  # a crash: no teardown runs
    expect(page.locator("#app-health")).to_have_attribute("data-state", "offline", timeout=TIMEOUT_MS)

    own_server.start()
    expect(page.locator("#app-health")).to_have_attribute("data-state", "ok", timeout=RECOVERY_MS)
    # The progress stream reconnects by itself and reads the job's end, as the new server recorded it.
    expect(page.locator("#capture-state")).to_have_text("interrupted", timeout=RECOVERY_MS)
    expect(page.locator("#capture-job-message")).to_contain_text("server stopped")
    job = call(own_server.base, "GET", f"/jobs/{job_id}")
    capture_id = job["result"]["capture_id"]
    row = page.locator(f'#capture-list tr[data-id="{capture_id}"]')
    expect(row).to_have_attribute("data-outcome", "interrupted", timeout=TIMEOUT_MS)
    expect(row.locator("td").nth(2)).to_contain_text("interrupted — the server stopped")
    page.locator("#tab-calibration").click()
    expect(page.locator("#cal-capture")).not_to_have_value(str(capture_id), timeout=TIMEOUT_MS)
    expect(page.locator(f'#cal-capture option[value="{capture_id}"]')).to_contain_text("interrupted")
