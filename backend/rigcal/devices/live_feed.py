"""The live feed of a rig's camera: one grab loop shared by every viewer, on the event bus.

Viewers never snap: the loop does, at most `rate_hz`, and only while someone watches (an open live
stream) or asks for a fresh frame. Every frame the camera snaps for anyone (a capture job included)
reaches the feed too; while a job holds the rig the feed shows at most `busy_rate_hz` of them (the
job's other frames are dropped at once, never encoded) and the loop adds a snap of its own only if
the camera has snapped nothing for `busy_max_age_s`. The frames shown on that cadence are `live`;
everyone watching is announced the same ones, so each is PNG-encoded once, on first request, whatever
the number of viewers (docs/devices.md, "Live view").
"""

import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import cv2
import numpy as np

from rigcal.devices.errors import DeviceError
from rigcal.errors import RigCalError

RECENT_FRAMES = 4  # kept for viewers still fetching a frame announced a moment ago
# Huffman coding only (a noisy camera frame gains nothing from LZ77 matching) and one fixed row filter:
# choosing a filter per row took twice the time for a file 12 % smaller (docs/bench-viewers.md).
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]


@dataclass
class LiveFrame:
    """One published frame: its sequence number, image, when its snap began (monotonic, and epoch) and ended."""

    seq: int
    image: np.ndarray
    started_s: float
    taken_at: float
    started_at: float = 0.0
    live: bool = True  # on the feed's cadence (announced to streams); False: snapped only for a fresh-frame request
    _png: bytes | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def png(self) -> bytes:
        """Return the frame as PNG bytes, encoded once for all viewers."""
        with self._lock:
            if self._png is None:
                ok, buf = cv2.imencode(".png", self.image, PNG_PARAMS)  # releases the GIL while it encodes
                if not ok:
                    raise DeviceError("the camera frame could not be encoded as PNG")
                self._png = buf.tobytes()
            return self._png

    def describe(self) -> dict:
        """Return what a live stream announces about the frame."""
        height, width = self.image.shape[:2]
        return {"seq": self.seq, "width_px": width, "height_px": height, "started_at": self.started_at,
                "taken_at": self.taken_at}


class LiveFeed:
    """One camera, one grab loop, any number of viewers; frames go to the bus topic `frames:<rig id>`."""

    def __init__(self, *, rig_id: str, camera, bus, rate_hz: float = 2.0, busy_rate_hz: float = 1.0,
                 is_busy: Callable[[], bool] = lambda: False, busy_max_age_s: float = 2.0) -> None:
        self.rig_id = rig_id
        self.camera = camera
        self.topic = f"frames:{rig_id}"
        self.interval_s = 1.0 / rate_hz
        self.busy_interval_s = 1.0 / busy_rate_hz
        self.busy_max_age_s = max(busy_max_age_s, self.busy_interval_s)
        self.bus = bus
        self._is_busy = is_busy
        self._cond = threading.Condition()
        self._viewers = 0
        self._requests: list[float] = []
        self._recent: deque[LiveFrame] = deque(maxlen=RECENT_FRAMES)
        self._live_s = float("-inf")  # when the newest live frame's snap began (monotonic)
        self._seen_s = float("-inf")  # when the newest snap the camera reported began, shown or not
        self._closed = False
        self._thread: threading.Thread | None = None
        self.grabs = 0  # snaps the loop made itself (benchmarks and tests read it)
        self.wakeups = 0  # times the loop woke to look (tests read it)
        camera.frame_listeners.append(self._on_frame)

    @property
    def viewers(self) -> int:
        """Return how many live streams are open."""
        with self._cond:
            return self._viewers

    @contextmanager
    def watching(self) -> Iterator[None]:
        """Count a viewer for the duration of a block; the loop runs while there is one."""
        with self._cond:
            self._viewers += 1
            self._ensure_thread()
            self._cond.notify_all()
        try:
            yield
        finally:
            with self._cond:
                self._viewers -= 1

    def frame(self, *, seq: int) -> LiveFrame | None:
        """Return a recently announced frame by number, else the newest (None before the first)."""
        with self._cond:
            for item in self._recent:
                if item.seq == seq:
                    return item
            return self._recent[-1] if self._recent else None

    def newest_live(self) -> LiveFrame | None:
        """Return the newest frame on the feed's cadence among the recent ones (None if there is none)."""
        with self._cond:
            return next((item for item in reversed(self._recent) if item.live), None)

    def fresh_frame(self, *, timeout_s: float = 10.0) -> LiveFrame:
        """Return a frame whose snap began after this call (concurrent callers share one snap)."""
        latest = self.bus.latest(self.topic)
        after = latest[0] if latest else 0  # read first: every frame begun after `asked_s` is newer
        asked_s = time.monotonic()
        with self._cond:
            self._requests.append(asked_s)
            self._ensure_thread()
            self._cond.notify_all()
        try:
            return self._await_frame(asked_s=asked_s, after=after, timeout_s=timeout_s)
        finally:
            with self._cond:
                self._requests.remove(asked_s)

    def close(self) -> None:
        """Stop the loop and stop listening to the camera."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
            thread = self._thread
        if self._on_frame in self.camera.frame_listeners:
            self.camera.frame_listeners.remove(self._on_frame)
        if thread is not None:
            thread.join(5.0)

    def _await_frame(self, *, asked_s: float, after: int, timeout_s: float) -> LiveFrame:
        deadline_s = asked_s + timeout_s
        while True:
            remaining_s = deadline_s - time.monotonic()
            got = self.bus.wait_newer(self.topic, after_seq=after, timeout_s=max(0.0, remaining_s))
            if got is None:
                raise DeviceError(f"camera {self.camera.name!r} gave no frame within {timeout_s} s",
                                  device=self.camera.name)
            after, value = got
            # A failed snap is published as its error, carrying when the snap began (set in _grab).
            if isinstance(value, RigCalError) and value.started_s >= asked_s:  # type: ignore[attr-defined]
                raise value
            if isinstance(value, LiveFrame) and value.started_s >= asked_s:
                return value

    def _on_frame(self, frame, started_s: float) -> None:
        # Called in whatever thread snapped (a job's worker, the loop); publishing is only a reference.
        with self._cond:
            self._seen_s = max(self._seen_s, started_s)
            if self._viewers == 0 and not self._requests:
                return  # nobody looks: keep no frame alive
            busy = self._is_busy()
            live = started_s - self._live_s >= (self.busy_interval_s if busy else self.interval_s)
            if busy and not live:
                return  # a job's frame between two shown ones: nobody is handed it, so nothing encodes it
            if live:
                self._live_s = started_s
        now, now_s = time.time(), time.monotonic()
        item = LiveFrame(seq=0, image=frame.image, started_s=started_s, taken_at=now,
                         started_at=now - (now_s - started_s), live=live)
        with self._cond:
            item.seq = self.bus.publish(self.topic, item)
            self._recent.append(item)

    def _ensure_thread(self) -> None:
        if self._thread is None or not self._thread.is_alive():
            self._thread = threading.Thread(target=self._run, name=f"live-{self.rig_id}", daemon=True)
            self._thread.start()

    def _due(self) -> bool:
        """Return whether the loop should snap now (called under the condition)."""
        now_s = time.monotonic()
        if self._is_busy():
            # A job snaps: its frames serve viewers and requests alike; the loop only fills a long gap.
            wanted = self._viewers > 0 or bool(self._requests)
            return wanted and now_s - self._seen_s >= self.busy_max_age_s
        newest_s = self._recent[-1].started_s if self._recent else float("-inf")
        if any(asked_s > newest_s for asked_s in self._requests):
            return True
        return self._viewers > 0 and now_s - self._live_s >= self.interval_s

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._viewers > 0 or self._requests)
                if self._closed:
                    return
                self.wakeups += 1
                due = self._due()
            if due:
                self._grab()
            with self._cond:
                if not self._closed and not (self._requests and self._due()):
                    self._cond.wait(self._sleep_s())

    def _sleep_s(self) -> float | None:
        """Return how long the loop may sleep before it can be due (None: until a viewer or request notifies).

        No polling: a thread that wakes for nothing still takes the GIL from the capture's thread.
        """
        now_s = time.monotonic()
        if self._is_busy():
            left_s = self.busy_max_age_s - (now_s - self._seen_s)
        elif self._viewers > 0:
            left_s = self.interval_s - (now_s - self._live_s)
        else:
            return None
        return min(max(left_s, 0.01), self.busy_max_age_s)

    def _grab(self) -> None:
        started_s = time.monotonic()
        try:
            self.grabs += 1
            self.camera.snap()  # the frame reaches the bus through _on_frame
        except RigCalError as exc:
            exc.started_s = started_s  # type: ignore[attr-defined]  # read back by _await_frame
            self.bus.publish(self.topic, exc)
            time.sleep(self.interval_s)  # a faulted camera is not retried faster than the frame rate
