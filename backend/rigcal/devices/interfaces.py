"""Device interfaces as template methods: public methods check state, units and limits; drivers fill in `_do_*`."""

import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from rigcal.devices.errors import DeviceError, DeviceStateError, LimitError, MoveInterrupted
from rigcal.devices.stage_state import MoveOutcome, Position, StageRecord, StageSnapshot, reached_target
from rigcal.devices.travel_limits import AxisLimits, StageLimits

__all__ = ["AxisLimits", "Camera", "Device", "DisplacementSensor", "Frame", "MoveOutcome", "Position", "Stage",
           "StageLimits", "StageSnapshot"]


class Device(ABC):
    """State shared by every device: a name, a fault, and one lock for its I/O."""

    kind = "device"

    def __init__(self, *, name: str) -> None:
        self.name = name
        self.fault: str | None = None
        self._lock = threading.RLock()

    def _check_ready(self) -> None:
        if self.fault is not None:
            raise DeviceStateError(f"{self.kind} {self.name!r} is faulted: {self.fault}")

    def _call(self, fn, *args, **kwargs):
        """Run a driver hook; a driver failure marks the device faulted and re-raises as DeviceError."""
        self._check_ready()
        try:
            with self._lock:
                return fn(*args, **kwargs)
        except DeviceError as exc:
            self.fault = exc.message
            raise
        except (OSError, TimeoutError, ValueError) as exc:
            self.fault = f"{type(exc).__name__}: {exc}"
            raise DeviceError(f"{self.kind} {self.name!r} failed: {self.fault}", device=self.name) from exc

    def reconnect(self) -> None:
        """Clear the fault and reopen the device."""
        with self._lock:
            self._do_reconnect()
            self.fault = None

    def _do_reconnect(self) -> None:
        """Reopen the transport; a no-op for devices without one."""


class Stage(Device):
    """A motorized XY or XYZ stage; every move is checked against the soft travel limits first.

    Every public method records what it learnt in `record` (docs/devices.md, "Reads never wait"), so
    the last known position and motion are readable without touching the device.
    """

    kind = "stage"
    # A move ends `reached` when it stands this close to its target on every axis (µm); drivers widen
    # it to their native resolution.
    reach_tolerance_um = 0.05

    def __init__(self, *, name: str, limits: StageLimits) -> None:
        super().__init__(name=name)
        self._limits = limits
        self.record = StageRecord()
        self._halts = 0

    @property
    def limits(self) -> StageLimits:
        """Return the soft travel limits."""
        return self._limits

    @property
    def has_z(self) -> bool:
        """Return whether the stage has a Z axis."""
        return self._limits.z is not None

    def snapshot(self) -> StageSnapshot:
        """Return the last known state without touching the device."""
        return self.record.snapshot()

    def position(self) -> Position:
        """Return the reported position in µm (read from the device, and recorded)."""
        previous = self.snapshot().position
        here = self._call(self._do_position)
        self.record.note(position=here)
        self._on_position(here, previous=previous)
        return here

    def known_position(self) -> Position:
        """Return the recorded position without touching the device; read it only if none was ever recorded.

        For requests that plan from where the stage stands (a job's default start): the holder and the idle
        poll keep the record current, and a rig in use refuses the job anyway.
        """
        known = self.snapshot().position
        return known if known is not None and self.fault is None else self.position()

    def try_refresh(self) -> bool:
        """Read the position only if nobody is using the device right now; return whether it was read."""
        if self.fault is not None or not self._lock.acquire(blocking=False):
            return False
        try:
            self.position()
            return True
        except DeviceError:
            return False  # the fault is recorded on the stage; the snapshot's reader sees it
        finally:
            self._lock.release()

    def move_abs(self, *, x_um: float, y_um: float, z_um: float | None = None, wait: bool = True,
                 must_reach: bool = True) -> MoveOutcome | None:
        """Move to an absolute position; outside the limits nothing moves. See `_run_move` for the outcome."""
        if z_um is not None and not self.has_z:
            raise LimitError("this stage has no Z axis", field="z_um")
        self._limits.check(x_um=x_um, y_um=y_um, z_um=z_um)
        target = Position(x_um=x_um, y_um=y_um, z_um=z_um)
        return self._run_move(target, self._do_move_abs, (x_um, y_um, z_um), wait=wait, must_reach=must_reach)

    def move_rel(self, *, dx_um: float, dy_um: float, dz_um: float = 0.0, wait: bool = True,
                 must_reach: bool = True) -> MoveOutcome | None:
        """Move by a relative step as one move; the target is checked against the limits first."""
        if dz_um and not self.has_z:
            raise LimitError("this stage has no Z axis", field="z_um")
        self._check_may_move()
        here = self.position()
        z_target = None if here.z_um is None else here.z_um + dz_um
        self._limits.check(x_um=here.x_um + dx_um, y_um=here.y_um + dy_um, z_um=z_target)
        target = Position(x_um=here.x_um + dx_um, y_um=here.y_um + dy_um, z_um=z_target)
        return self._run_move(target, self._do_move_rel, (dx_um, dy_um, dz_um), wait=wait, must_reach=must_reach)

    def is_moving(self) -> bool:
        """Return whether any axis is moving."""
        return bool(self._call(self._do_is_moving))

    def wait(self, *, timeout_s: float = 60.0) -> None:
        """Block until the stage stands still."""
        self._call(self._do_wait, timeout_s)

    def halt(self) -> None:
        """Stop all motion now, even during another thread's wait() and on a faulted stage."""
        # Not under the device lock: wait() holds it for the whole move, and a halt must preempt it.
        # Drivers keep _do_halt safe on their own (a serial transport has its own line lock).
        self._halts += 1
        try:
            self._do_halt()
        except (OSError, TimeoutError, ValueError) as exc:
            self.fault = f"{type(exc).__name__}: {exc}"
            raise DeviceError(f"{self.kind} {self.name!r} failed to halt: {self.fault}", device=self.name) from exc

    def require_homing(self, *, reason: str) -> None:
        """Mark the stage as having lost its origin: moves are refused until it is homed."""
        self.record.note(homing_required=reason)

    def _check_may_move(self) -> None:
        self._check_ready()
        reason = self.snapshot().homing_required
        if reason is not None:
            raise DeviceStateError(f"stage {self.name!r} must be homed before it moves: {reason}", field="rig_id")

    def _run_move(self, target: Position, hook, args: tuple, *, wait: bool, must_reach: bool) -> MoveOutcome | None:
        """Send a move, wait, read where it ended; a move that ends short raises MoveInterrupted if must_reach.

        A DeviceError on the way says in `may_have_moved` whether the move could have started.
        """
        self._check_may_move()
        halts, sent = self._halts, self._commands_sent()
        self.record.note(moving=True, target=target)
        self._on_move_start(target)
        try:
            self._call(hook, *args)
        except DeviceError as exc:
            exc.may_have_moved = self._commands_sent() > sent
            self.record.note(moving=False)
            raise
        if not wait:
            return None
        try:
            self.wait()
            here = self.position()
        except DeviceError as exc:
            exc.may_have_moved = True
            raise
        finally:
            self.record.note(moving=False)
        reached = reached_target(target=target, position=here, tolerance_um=self.reach_tolerance_um)
        outcome = MoveOutcome(target=target, position=here, reached=reached, halted=self._halts != halts)
        self.record.note(last_move=outcome)
        if must_reach and not outcome.reached:
            why = "was halted" if outcome.halted else "stopped short"
            raise MoveInterrupted(f"stage {self.name!r} {why}: at ({here.x_um:.3f}, {here.y_um:.3f}) µm, target "
                                  f"({target.x_um:.3f}, {target.y_um:.3f}) µm", outcome=outcome.to_dict())
        return outcome

    def _commands_sent(self) -> int:
        """Return how many motion commands may have reached the controller so far (drivers count them)."""
        return 0

    def _on_move_start(self, target: Position) -> None:
        """Note that a move toward `target` is about to be sent (drivers watch its busy flag); nothing by default."""

    def _on_position(self, here: Position, *, previous: Position | None) -> None:
        """Look at a fresh reading next to the one before (drivers detect a lost origin here); nothing by default."""

    @abstractmethod
    def _do_position(self) -> Position: ...

    @abstractmethod
    def _do_move_abs(self, x_um: float, y_um: float, z_um: float | None) -> None: ...

    @abstractmethod
    def _do_move_rel(self, dx_um: float, dy_um: float, dz_um: float) -> None: ...

    @abstractmethod
    def _do_is_moving(self) -> bool: ...

    @abstractmethod
    def _do_wait(self, timeout_s: float) -> None: ...

    @abstractmethod
    def _do_halt(self) -> None: ...


@dataclass(frozen=True)
class Frame:
    """One camera image (grayscale, uint8 or uint16) with its metadata."""

    image: np.ndarray
    meta: dict = field(default_factory=dict)


class Camera(Device):
    """A camera that snaps grayscale frames; every frame snapped is also handed to its listeners.

    A listener (the rig's live feed) gets `(frame, started_s)` with the monotonic time the snap began,
    so a job's own frames serve the live view too and nobody snaps twice for the same picture.
    """

    kind = "camera"

    def __init__(self, *, name: str) -> None:
        super().__init__(name=name)
        self.frame_listeners: list = []

    def snap(self) -> Frame:
        """Capture one frame; colour is converted to grayscale."""
        started_s = time.monotonic()
        frame = self._call(self._do_snap)
        if frame.image.ndim != 2:
            raise DeviceError(f"camera {self.name!r} returned a {frame.image.ndim}-D image", device=self.name)
        for listener in list(self.frame_listeners):
            listener(frame, started_s)
        return frame

    @property
    @abstractmethod
    def shape_px(self) -> tuple[int, int]:
        """Return (height, width) in pixels."""

    @abstractmethod
    def _do_snap(self) -> Frame: ...


class DisplacementSensor(Device):
    """A laser displacement sensor reading a distance in µm."""

    kind = "sensor"

    def read_um(self) -> float:
        """Return one reading in µm."""
        value = float(self._call(self._do_read_um))
        if not np.isfinite(value):
            raise DeviceError(f"sensor {self.name!r} is out of range", device=self.name)
        return value

    @abstractmethod
    def _do_read_um(self) -> float: ...
