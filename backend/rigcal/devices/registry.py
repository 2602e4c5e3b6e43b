"""Rigs: a named group of devices, and the registry the app holds them in."""

import logging
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial

from rigcal.devices.clock import RealClock, SimClock
from rigcal.devices.errors import DeviceStateError, RigBusyError
from rigcal.devices.interfaces import Camera, DisplacementSensor, Stage
from rigcal.devices.live_feed import LiveFeed
from rigcal.devices.oracle import Oracle
from rigcal.devices.rig_monitor import RigMonitor
from rigcal.errors import NotFoundError

log = logging.getLogger(__name__)


class RigLease:
    """Who holds a rig: a job or a manual operation; at most one at a time, and never two moves at once.

    Acquiring never waits: a rig already held answers RigBusyError (409) naming its holder. Halt does not
    take the lease (it must preempt whoever holds the rig).
    """

    def __init__(self, *, rig_id: str) -> None:
        self._rig_id = rig_id
        self._lock = threading.Lock()
        self._holder: str | None = None

    @property
    def holder(self) -> str | None:
        """Return the holder's label ("job <id>", "manual move", ...) or None."""
        with self._lock:
            return self._holder

    def acquire(self, *, holder: str) -> None:
        """Take the rig, or raise RigBusyError naming who has it."""
        with self._lock:
            if self._holder is not None:
                raise RigBusyError(f"rig {self._rig_id!r} is busy ({self._holder}); halt it first", field="rig_id")
            self._holder = holder

    def relabel(self, *, holder: str) -> None:
        """Rename the holder (a job gets its id once it is stored)."""
        with self._lock:
            self._holder = holder

    def release(self) -> None:
        """Give the rig back."""
        with self._lock:
            self._holder = None

    @contextmanager
    def hold(self, *, holder: str) -> Iterator[None]:
        """Hold the rig for a block (a manual move from its first command to its last reply)."""
        self.acquire(holder=holder)
        try:
            yield
        finally:
            self.release()


@dataclass
class Rig:
    """One rig: a stage, a camera, optional sensors; `closers` release ports, emulator threads and fds.

    `oracle` is None on hardware; a simulated rig carries its simulator's oracle (devices/oracle.py), the
    only way production code learns the truth. `clock` is the time the rig's dwells pass in (real on
    hardware, simulated on a virtual rig); `preset` the virtual preset it was built from, stored with it.
    """

    id: str
    name: str
    kind: str
    stage: Stage
    camera: Camera | None = None
    sensors: dict[str, DisplacementSensor] = field(default_factory=dict)
    oracle: Oracle | None = None
    clock: RealClock | SimClock | None = None
    preset: str | None = None
    objective: str | None = None
    binning: int = 1
    nominal_um_per_px: float | None = None
    ruler_pitch_um: float | None = None  # the calibration ruler under the camera; None: no ruler in view
    datasheet: dict | None = None  # the stage's stated ISO 230-2 figures, from the rig file
    closers: list[Callable[[], None]] = field(default_factory=list)
    lease: RigLease = field(init=False)
    feed: LiveFeed | None = None  # the live feed of the camera, set when the app starts

    def __post_init__(self) -> None:
        self.lease = RigLease(rig_id=self.id)

    def require_camera(self) -> Camera:
        """Return the rig's camera; a rig without one gives DeviceStateError (409)."""
        if self.camera is None:
            raise DeviceStateError(f"rig {self.id!r} has no camera", field="rig_id")
        return self.camera

    def devices(self) -> list:
        """Return every device of the rig."""
        return [d for d in (self.stage, self.camera, *self.sensors.values()) if d is not None]

    def faults(self) -> list[dict]:
        """Return the faults of the rig's devices."""
        return [{"device": d.name, "kind": d.kind, "message": d.fault} for d in self.devices() if d.fault]

    def close(self) -> None:
        """Release every port and emulator of the rig, last opened first; never raises."""
        while self.closers:
            closer = self.closers.pop()
            try:
                closer()
            except Exception:  # shutdown must release the rest even if one resource is already broken
                log.exception("closing a resource of rig %s failed", self.id)


def _held_by_job(lease: RigLease) -> bool:
    return (lease.holder or "").startswith("job")


class RigRegistry:
    """The configured rigs, by id, in configuration order."""

    def __init__(self, rigs: list[Rig]) -> None:
        self._rigs = {rig.id: rig for rig in rigs}
        self._monitor: RigMonitor | None = None

    def start(self, *, bus, poll_s: float = 2.0, live_rate_hz: float = 2.0) -> None:
        """Give each camera its live feed on the bus and start the idle poll (reads each stage once now)."""
        for rig in self._rigs.values():
            if rig.camera is not None and rig.feed is None:
                rig.feed = LiveFeed(rig_id=rig.id, camera=rig.camera, bus=bus, rate_hz=live_rate_hz,
                                    is_busy=partial(_held_by_job, rig.lease))
        self._monitor = RigMonitor(rigs=self.all(), interval_s=poll_s).start()

    def get(self, rig_id: str) -> Rig:
        """Return a rig or raise NotFoundError."""
        try:
            return self._rigs[rig_id]
        except KeyError:
            raise NotFoundError(f"no rig {rig_id!r}; configured: {', '.join(self._rigs)}", field="rig_id") from None

    def all(self) -> list[Rig]:
        """Return every rig."""
        return list(self._rigs.values())

    def close(self) -> None:
        """Stop the idle poll and the live feeds, then close every rig (at shutdown)."""
        if self._monitor is not None:
            self._monitor.stop()
        for rig in self._rigs.values():
            if rig.feed is not None:
                rig.feed.close()
            rig.close()
