"""Clocks: real time for hardware, simulated time so tests never wait out simulated moves."""

import threading
import time


class RealClock:
    """Wall-clock time."""

    def now_s(self) -> float:
        """Return monotonic seconds."""
        return time.monotonic()

    def sleep_s(self, seconds: float) -> None:
        """Sleep for real."""
        if seconds > 0:
            time.sleep(seconds)


class SimClock:
    """Simulated time: sleeping advances the clock, optionally sleeping a scaled real time too."""

    def __init__(self, *, start_s: float = 0.0, real_time_scale: float = 0.0) -> None:
        self._now_s = start_s
        self._scale = real_time_scale
        self._lock = threading.Lock()

    def now_s(self) -> float:
        """Return simulated seconds."""
        with self._lock:
            return self._now_s

    def sleep_s(self, seconds: float) -> None:
        """Advance simulated time by `seconds` (and sleep scale × seconds of real time)."""
        if seconds <= 0:
            return
        if self._scale > 0:
            time.sleep(seconds * self._scale)
        with self._lock:
            self._now_s += seconds

    def advance_s(self, seconds: float) -> None:
        """Advance simulated time without sleeping (for tests)."""
        with self._lock:
            self._now_s += max(0.0, seconds)
