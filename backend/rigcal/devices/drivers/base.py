"""What every serial stage driver shares: axis unit conversion, busy polling, halt, speed and reconnect.

Unit conversion is exact: a controller's native unit is held as a Fraction of a µm, so native → µm is
one exact rational product rounded once to the nearest float; µm → native rounds once, to the nearest
integer native unit (ties to even), and nowhere else.
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from rigcal.devices.clock import RealClock
from rigcal.devices.drivers.busy_watch import MoveWatch
from rigcal.devices.errors import DeviceError
from rigcal.devices.interfaces import Position, Stage, StageLimits
from rigcal.devices.transport import SerialTransport
from rigcal.errors import ValidationError

# After a move is sent, "not busy" is not believed for this long unless busy was seen or the stage reads
# at its target (s; docs/devices.md, "A busy flag that rises late"). Config key `busy_rise_window_s`.
BUSY_RISE_WINDOW_S = 0.5


@dataclass(frozen=True)
class AxisScale:
    """One stage axis: µm per native unit (exact) and the sign from controller frame to stage frame."""

    um_per_unit: Fraction
    sign: int = 1

    def to_um(self, *, native: str | float) -> float:
        """Convert a native reading (a numeric string is taken exactly) to stage-frame µm."""
        return float(self.sign * Fraction(native) * self.um_per_unit)

    def to_native(self, *, um: float) -> int:
        """Convert stage-frame µm to the nearest whole native unit (the only rounding)."""
        return round(self.sign * Fraction(um) / self.um_per_unit)


def make_transport(*, config: dict, device: str, command_terminator: bytes, reply_terminator: bytes,
                          default_baud: int) -> SerialTransport:
    """Return the transport a config dict names (`port`, `baud`, optional `reply_timeout_s`, `query_retries`)."""
    if "port" not in config:
        raise ValidationError(f"stage {device!r} needs a port", field="port")
    return SerialTransport(url=str(config["port"]), baud=int(config.get("baud", default_baud)), device=device,
                           command_terminator=command_terminator, reply_terminator=reply_terminator,
                           reply_timeout_s=float(config.get("reply_timeout_s", 1.0)),
                           query_retries=int(config.get("query_retries", 2)))


def parse_axis_sign(*, table: dict, axis: str) -> int:
    """Return an axis sign (+1 or -1) from its config table."""
    sign = int(table.get("sign", 1))
    if sign not in (1, -1):
        raise ValidationError(f"axes.{axis}.sign must be 1 or -1, not {sign}", field=f"axes.{axis}.sign")
    return sign


class SerialStage(Stage):
    """A Stage whose controller sits on a SerialTransport; drivers implement the protocol hooks."""

    def __init__(self, *, name: str, limits: StageLimits, transport: SerialTransport,
                 axes: dict[str, AxisScale], clock=None, poll_s: float = 0.01,
                 busy_rise_window_s: float = BUSY_RISE_WINDOW_S) -> None:
        super().__init__(name=name, limits=limits)
        self.transport = transport
        self.axes = dict(axes)
        self.clock = clock or RealClock()
        self.poll_s = poll_s
        self.busy_rise_window_s = busy_rise_window_s
        self._watch: MoveWatch | None = None
        self._motions_sent = 0
        self._homing = False

    @property
    def reach_tolerance_um(self) -> float:  # type: ignore[override]  # a class constant on Stage
        """Return how close a move must end to its target: half the coarsest native unit (rounding), at least 0.05."""
        coarsest_um = max(float(scale.um_per_unit) for scale in self.axes.values())
        return max(Stage.reach_tolerance_um, coarsest_um / 2 + 1e-9)

    def connect(self) -> None:
        """Open the line and put the controller in the state the driver expects."""
        self._call(self._open_and_init)

    def set_speed(self, *, speed_um_s: float) -> None:
        """Set the travel speed of every axis, in µm/s."""
        if not speed_um_s > 0:
            raise ValidationError(f"speed_um_s must be positive, not {speed_um_s}", field="speed_um_s")
        self._call(self._do_set_speed, speed_um_s)

    def home(self) -> None:
        """Run the controller's homing move and wait for it (soft limits do not apply); the origin is then known."""
        self._homing = True
        try:
            self._watch = MoveWatch(target=None, sent_s=self.clock.now_s(), halts=self._halts)
            self._call(self._do_home)
            self.wait()
            self.record.note(homing_required=None)
            self.position()
        finally:
            self._homing = False

    def _open_and_init(self) -> None:
        self.transport.open()
        self._do_init()

    def _do_reconnect(self) -> None:
        self._watch = None
        self.transport.reopen()
        self._do_init()

    def _commands_sent(self) -> int:
        return self._motions_sent

    def _send_motion(self, send: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Run one motion command's exchange; once its bytes are out it counts as possibly started, unless refused."""
        written, refused = self.transport.commands_written, False
        try:
            return send(*args, **kwargs)
        except DeviceError as exc:
            refused = exc.rejected
            raise
        finally:
            if not refused and self.transport.commands_written > written:
                self._motions_sent += 1

    def _do_init(self) -> None:
        """Bring the controller to the driver's mode after opening (nothing by default)."""

    def _do_wait(self, timeout_s: float) -> None:
        deadline_s = self.clock.now_s() + timeout_s
        while self._do_is_moving():
            if self.clock.now_s() >= deadline_s:
                raise TimeoutError(f"stage {self.name!r} still moving after {timeout_s} s")
            self.clock.sleep_s(self.poll_s)

    def _do_is_moving(self) -> bool:
        """Return whether the stage moves; right after a move, "not busy" is believed only as busy_watch.py says."""
        busy = self._read_busy()
        watch = self._watch
        if watch is not None:
            if busy:
                watch.busy_seen = True
            elif not watch.still_means_done(read_position=self._do_position, now_s=self.clock.now_s(),
                                            halts=self._halts, window_s=self.busy_rise_window_s,
                                            tolerance_um=self.reach_tolerance_um):
                return True
            else:
                self._watch = None
        return busy or self._finish_still()

    def _note_busy(self) -> None:
        """Record that a reply to the move itself said busy (Zaber's move reply, Prior's `$` right behind)."""
        if self._watch is not None:
            self._watch.busy_seen = True

    def _on_move_start(self, target: Position) -> None:
        self._watch = MoveWatch(target=target, sent_s=self.clock.now_s(), halts=self._halts)

    def _on_position(self, here: Position, *, previous: Position | None) -> None:
        reason = None if self._homing else origin_loss(here=here, previous=previous, target=self.snapshot().target,
                                                       tolerance_um=self.reach_tolerance_um)
        if reason is not None:
            self.require_homing(reason=reason)

    def _read_busy(self) -> bool:
        """Return the controller's own busy flag (one query)."""
        raise NotImplementedError

    def _finish_still(self) -> bool:
        """Settle what a stopped move still owes (Prior's late `R`); return whether it still counts as moving."""
        return False

    def _native_targets(self, *, x_um: float, y_um: float, z_um: float | None) -> dict[str, int]:
        values = {"x": x_um, "y": y_um, "z": z_um}
        return {a: self.axes[a].to_native(um=um) for a in self.axes if (um := values[a]) is not None}

    def _native_deltas(self, *, dx_um: float, dy_um: float, dz_um: float) -> dict[str, int]:
        values = {"x": dx_um, "y": dy_um, "z": dz_um}
        return {a: self.axes[a].to_native(um=values[a]) for a in self.axes if values[a]}

    def _position_from(self, native: Mapping[str, str | int]) -> Position:
        um = {a: self.axes[a].to_um(native=v) for a, v in native.items()}
        return Position(x_um=um["x"], y_um=um["y"], z_um=um.get("z"))

    def _do_set_speed(self, speed_um_s: float) -> None:
        raise NotImplementedError

    def _do_home(self) -> None:
        raise NotImplementedError


def origin_loss(*, here: Position, previous: Position | None, target: Position | None,
                tolerance_um: float) -> str | None:
    """Return why a reading shows a lost origin, or None: every axis at exactly 0 with no reason to be there.

    A controller that restarts (power cycle, reset) counts from 0 wherever the stage stands, and neither the
    MS-2000 nor the ProScan says that it restarted (docs/devices.md, "Power cycle"; Zaber does, with a flag).
    So a reading of exactly 0 on every axis, when the reading before was elsewhere and no move was sent
    toward 0, is a lost origin.
    """
    values = [v for v in (here.x_um, here.y_um, here.z_um) if v is not None]
    if previous is None or any(v != 0.0 for v in values) or previous.distance_um(here) <= tolerance_um:
        return None
    if target is not None and target.distance_um(here) <= tolerance_um:
        return None
    return (f"the position jumped from ({previous.x_um:.1f}, {previous.y_um:.1f}) µm to (0, 0) with no move "
            "sent there: the controller restarted (power cycle?) and its origin is lost")
