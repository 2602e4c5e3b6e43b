"""The step guide on the Rig tab, on a fresh server of its own: it says where the rig stands (captured?
calibrated? validated? profile active, until when?) from what the server stores, and its next action is
one click that starts it.

The tests run in file order on one database: a fresh rig, then one capture taken by the guide's button,
one calibration started by it (~30-120 s), a three-trial batch and an activation.
"""

import json
import time
import urllib.request

from playwright.sync_api import Page, expect

from tests.browser.conftest import own_server_fixtures
from tests.conftest import poll_until

RIG = "virtual"
TIMEOUT_MS = 10_000
CALIBRATION_TIMEOUT_MS = 300_000


own_server, browser_context_args = own_server_fixtures("guide-data")


def call(base: str, method: str, path: str, body: dict | None = None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"{base}/api/v1{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as response:
        return json.load(response)


def wait_idle(base: str) -> None:
    deadline = time.monotonic() + 60
    while call(base, "GET", f"/rigs/{RIG}")["status"] == "busy":
        assert time.monotonic() < deadline
        time.sleep(0.05)


def open_guide(page: Page, base: str):
    wait_idle(base)
    page.set_viewport_size({"width": 1366, "height": 768})
    page.goto("/")
    guide = page.locator("#guide")
    expect(page.locator("#guide-steps li")).to_have_count(5, timeout=TIMEOUT_MS)
    return guide


def step(page: Page, key: str):
    return page.locator(f'#guide-steps li[data-step="{key}"]')


def test_a_fresh_rig_is_guided_to_its_first_capture_in_one_click(page: Page, own_server):
    guide = open_guide(page, own_server.base)
    expect(guide).to_have_attribute("data-next", "capture")
    expect(step(page, "capture")).to_contain_text("no complete capture")
    expect(step(page, "calibrate")).to_have_attribute("data-state", "todo")
    action = step(page, "capture").locator("button")
    expect(action).to_be_in_viewport()  # the next action is on the first screen
    with page.expect_response(lambda r: r.url.endswith("/capture-sequences")) as started:
        action.click()
    assert started.value.status == 202
    expect(page.locator("#panel-capture")).to_be_visible()  # its progress is in view
    expect(page.locator("#capture-state")).to_have_text("succeeded", timeout=120_000)
    capture_id = call(own_server.base, "GET", f"/jobs/{started.value.json()['job_id']}")["result"]["capture_id"]
    page.locator("#tab-rig").click()
    expect(step(page, "capture")).to_have_attribute("data-state", "done", timeout=TIMEOUT_MS)
    expect(step(page, "capture")).to_contain_text(f"capture {capture_id} · 41 frames")
    expect(guide).to_have_attribute("data-next", "calibrate")
    expect(step(page, "calibrate").locator("button")).to_have_text(f"Calibrate capture {capture_id}")


def test_a_newer_cancelled_capture_is_not_the_one_offered(page: Page, own_server):
    wait_idle(own_server.base)
    complete = max(c["id"] for c in call(own_server.base, "GET", "/captures") if c["status"] == "complete")
    job_id = call(own_server.base, "POST", f"/rigs/{RIG}/capture-sequences", {"plan": "paper"})["job_id"]
    poll_until(lambda: call(own_server.base, "GET", f"/jobs/{job_id}"), lambda job: (job["result"] or {}).get("frames"),
               timeout_s=60.0, what=f"capture job {job_id} storing a frame")
    call(own_server.base, "POST", f"/jobs/{job_id}/cancel")
    open_guide(page, own_server.base)
    expect(step(page, "capture")).to_contain_text(f"capture {complete} ·")
    expect(step(page, "capture")).to_contain_text("cancelled: not usable")
    expect(step(page, "calibrate").locator("button")).to_have_text(f"Calibrate capture {complete}")


def test_calibrate_then_validate_then_activate_with_its_expiry(page: Page, own_server):
    open_guide(page, own_server.base)
    with page.expect_response(lambda r: r.url.endswith("/calibrations")) as started:
        step(page, "calibrate").locator("button").click()
    assert started.value.status == 202
    expect(page.locator("#panel-calibration")).to_be_visible()
    expect(page.locator("#cal-state")).to_have_attribute("data-state", "succeeded", timeout=CALIBRATION_TIMEOUT_MS)
    job = call(own_server.base, "GET", f"/jobs/{started.value.json()['job_id']}")
    set_id = job["result"]["coefficient_set_id"]
    page.locator("#tab-rig").click()
    expect(step(page, "calibrate")).to_have_attribute("data-state", "done", timeout=TIMEOUT_MS)
    expect(step(page, "calibrate")).to_contain_text(f"coefficient set {set_id}")
    expect(step(page, "validate").locator("button")).to_have_text(
        f"Validate set {set_id} (single-shot batch of 50 clicks)")
    # The button runs the Validation tab's batch form, so its label follows that form's trials.
    page.locator("#tab-validation").click()
    page.locator("#val-batch-trials").fill("12")
    page.locator("#tab-rig").click()
    expect(step(page, "validate").locator("button")).to_have_text(
        f"Validate set {set_id} (single-shot batch of 12 clicks)", timeout=TIMEOUT_MS)
    page.locator("#tab-validation").click()
    page.locator("#val-batch-trials").fill("50")
    page.locator("#tab-rig").click()
    expect(step(page, "profile")).to_contain_text("no active profile")

    # A small batch through the API (the guide's button would run the form's 50 clicks): the guide judges what is stored.
    wait_idle(own_server.base)
    batch = call(own_server.base, "POST", f"/rigs/{RIG}/single-shot-batch",
                 {"coefficient_set_id": set_id, "models": ["full"], "trials": 3})
    deadline = time.monotonic() + 180
    while (job := call(own_server.base, "GET", f"/jobs/{batch['job_id']}"))["state"] not in ("succeeded", "failed"):
        assert time.monotonic() < deadline, job
        time.sleep(0.2)
    assert job["state"] == "succeeded", job
    stats = call(own_server.base, "GET", f"/validation-runs/{job['result']['run_id']}")["summary"]["full"]
    passed = stats["max_um"] <= 0.25 and stats["within_0p2_share"] >= 0.82  # paper 000 §5.2 (docs/targets.md)
    expect(step(page, "validate")).to_contain_text(f"batch run {job['result']['run_id']}, model full: "
                                                   + ("PASS" if passed else "FAIL"), timeout=TIMEOUT_MS)
    expect(step(page, "validate")).to_have_attribute("data-state", "done" if passed else "next")

    profile = call(own_server.base, "PUT", f"/rigs/{RIG}/profile", {"coefficient_set_id": set_id, "activated_by": "TS"})
    expires = profile["active"]["expires_at"][:10]
    expect(step(page, "profile")).to_contain_text(f"set {set_id} active, by TS · expires {expires}",
                                                  timeout=TIMEOUT_MS)
    expect(step(page, "profile")).to_contain_text(f"in {int(profile['active']['days_left'])} days")
    expect(step(page, "profile")).to_have_attribute("data-state", "done")
    if not passed:
        return  # the guide keeps offering the validation; the export step is not next
    # The last step hands the work out: the active set's report and profile, one click each.
    expect(page.locator("#guide")).to_have_attribute("data-next", "export")
    expect(step(page, "export").locator("a")).to_have_count(2)
    assert step(page, "export").locator("a").first.get_attribute("href").endswith(f"/coefficient-sets/{set_id}/report.pdf")
