"""The live feed: one grab loop per camera, only while watched, sharing every frame the camera snaps."""

import threading
import time

import cv2
import numpy as np
import pytest

from rigcal.devices.interfaces import Frame
from rigcal.devices.live_feed import LiveFeed
from rigcal.devices.simulated.rig import build_virtual_rig
from rigcal.events import EventBus


@pytest.fixture
def feed():
    rig = build_virtual_rig()
    busy = {"value": False}
    live = LiveFeed(rig_id=rig.id, camera=rig.camera, bus=EventBus(), rate_hz=4.0, busy_rate_hz=1.0,
                    is_busy=lambda: busy["value"], busy_max_age_s=60.0)
    live.busy = busy
    yield live
    live.close()


def test_nothing_is_grabbed_while_nobody_watches(feed):
    time.sleep(0.3)
    assert feed.grabs == 0 and feed.bus.latest(feed.topic) is None


def test_a_viewer_starts_the_loop_and_leaving_stops_it(feed):
    with feed.watching():
        got = feed.bus.wait_newer(feed.topic, after_seq=0, timeout_s=10)
        assert got is not None and got[1].image.shape == (900, 1200)
    time.sleep(2 * feed.interval_s + 0.3)  # a grab in progress when the viewer left may still land
    stopped_at = feed.grabs
    time.sleep(3 * feed.interval_s)
    assert feed.grabs == stopped_at


def test_concurrent_fresh_frame_requests_share_one_snap(feed):
    barrier, frames = threading.Barrier(6), []

    def ask():
        barrier.wait()
        frames.append(feed.fresh_frame(timeout_s=20))

    threads = [threading.Thread(target=ask) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert len(frames) == 6
    assert feed.grabs <= 2, "requests that arrive together are served by the same snap"
    assert all(f.started_s >= 0 for f in frames)


def test_a_fresh_frame_is_never_older_than_the_request(feed):
    with feed.watching():
        feed.bus.wait_newer(feed.topic, after_seq=0, timeout_s=10)
        asked = time.monotonic()
        frame = feed.fresh_frame(timeout_s=20)
    assert frame.started_s >= asked


def offer(feed, *, image, started_s: float) -> int | None:
    """Hand the feed a frame as the camera does after a snap that began at `started_s`; return the seq shown."""
    before = feed.bus.latest(feed.topic)
    for listener in list(feed.camera.frame_listeners):
        listener(Frame(image=image), started_s)
    after = feed.bus.latest(feed.topic)
    return after[0] if after != before else None


def test_while_busy_the_jobs_frames_are_shown_at_the_busy_rate_and_the_loop_snaps_nothing(feed):
    feed.busy["value"] = True  # a job holds the rig and snaps; the loop adds no snap of its own
    with feed.watching():
        _, first = feed.bus.wait_newer(feed.topic, after_seq=0, timeout_s=10)  # the loop's first (nothing yet)
        grabs = feed.grabs
        # The job's snaps every 0.3 s: at 1 per second only those 1.2 s and 2.4 s after the first are shown.
        shown = [offer(feed, image=first.image, started_s=first.started_s + 0.3 * k) for k in range(1, 9)]
    assert [seq is not None for seq in shown] == [False, False, False, True, False, False, False, True]
    assert feed.grabs == grabs, "the job's frames were shown; the loop snapped nothing"
    assert all(feed.frame(seq=seq).live for seq in shown if seq is not None)


def test_while_busy_the_loop_sleeps_instead_of_polling(feed):
    feed.busy["value"] = True  # the camera snapped a moment ago: nothing can be due for busy_max_age_s (60 s)
    with feed.watching():
        feed.bus.wait_newer(feed.topic, after_seq=0, timeout_s=10)
        woke = feed.wakeups
        time.sleep(1.0)  # a loop polling at a quarter of the 0.25 s interval would wake 16 times here
        assert feed.wakeups - woke <= 1, f"the loop woke {feed.wakeups - woke} times for nothing"


def test_a_frame_snapped_between_two_live_ones_is_served_but_not_live():
    rig = build_virtual_rig()
    slow = LiveFeed(rig_id=rig.id, camera=rig.camera, bus=EventBus(), rate_hz=0.1)  # the loop's next snap: 10 s on
    try:
        with slow.watching():
            _, first = slow.bus.wait_newer(slow.topic, after_seq=0, timeout_s=10)
            between = offer(slow, image=first.image, started_s=first.started_s + 1.0)  # e.g. for a fresh-frame request
            assert between is not None and not slow.frame(seq=between).live
            assert slow.newest_live() is first
            on_time = offer(slow, image=first.image, started_s=first.started_s + 10.0)
            assert slow.frame(seq=on_time).live and slow.newest_live().seq == on_time
    finally:
        slow.close()


def test_a_frame_is_encoded_once_and_decodes_to_the_image(feed):
    frame = feed.fresh_frame(timeout_s=20)
    png = frame.png()
    assert frame.png() is png
    assert np.array_equal(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED), frame.image)
    assert feed.frame(seq=frame.seq) is frame
