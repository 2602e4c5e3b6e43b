"""Zaber ASCII driver: `/AA X cmd\\n` → `@AA X OK|RJ BUSY|IDLE -- data\\r\\n`; moves answer BUSY, `/AA 0` is polled.

Positions are microsteps with a configured µm per microstep; one (address, axis number) per stage axis.
Rejections (`RJ`) become DeviceError with Zaber's reason. Sources: docs/devices.md.
"""

from dataclasses import dataclass
from fractions import Fraction

from rigcal.devices.drivers.base import BUSY_RISE_WINDOW_S, AxisScale, SerialStage, make_transport, parse_axis_sign
from rigcal.devices.errors import DeviceError
from rigcal.devices.interfaces import Position, StageLimits
from rigcal.devices.transport import SerialTransport
from rigcal.errors import ValidationError

# maxspeed is in microsteps/s × 1.6384 (Zaber ASCII manual, "maxspeed"; see docs/devices.md).
SPEED_UNIT_PER_USTEP_S = 1.6384
DEFAULT_AXIS_NUMBERS = {"x": 1, "y": 2, "z": 3}
# Zaber's factory microstep resolution (microsteps per full step); the config's um_per_microstep holds for
# the resolution it names (`microstep_resolution`), and the controller's `resolution` setting must match.
DEFAULT_RESOLUTION = 64
# Warning flags that say the axis has no reference position: WR (firmware 7), WH "not homed" (firmware 6).
ORIGIN_LOST_FLAGS = {"WR": "no reference position", "WH": "not homed"}


@dataclass(frozen=True)
class ZaberReply:
    """One reply line: `@AA X [id] OK|RJ BUSY|IDLE <warning flag> <data>`."""

    address: int
    axis: int
    accepted: bool
    busy: bool
    warning: str
    data: str


def parse_zaber_reply(*, line: str) -> ZaberReply:
    """Parse a reply line; anything malformed raises ValueError."""
    if not line.startswith("@"):
        raise ValueError(f"not a Zaber reply: {line!r}")
    parts = line[1:].split(" ")
    if len(parts) >= 6 and parts[2].isdigit():
        del parts[2]  # an optional message ID sits between the axis and the reply flag
    if len(parts) < 6 or parts[2] not in ("OK", "RJ") or parts[3] not in ("BUSY", "IDLE"):
        raise ValueError(f"malformed Zaber reply: {line!r}")
    return ZaberReply(address=int(parts[0]), axis=int(parts[1]), accepted=parts[2] == "OK",
                      busy=parts[3] == "BUSY", warning=parts[4], data=" ".join(parts[5:]))


COMMAND_TERMINATOR, REPLY_TERMINATOR, DEFAULT_BAUD = b"\n", b"\r\n", 115200


@dataclass(frozen=True)
class ZaberAxis:
    """Where a stage axis lives on the chain: device address and axis number."""

    address: int
    number: int


def _is_message(line: str) -> bool:
    """Info (`#`) and alert (`!`) messages are not replies."""
    return line.startswith(("#", "!"))


class ZaberStage(SerialStage):
    """Zaber linear axes as one XY(Z) stage."""

    def __init__(self, *, name: str, limits: StageLimits, transport: SerialTransport,
                 wiring: dict[str, ZaberAxis], scales: dict[str, AxisScale], clock=None,
                 poll_s: float = 0.01, resolutions: dict[str, int] | None = None,
                 busy_rise_window_s: float = BUSY_RISE_WINDOW_S) -> None:
        super().__init__(name=name, limits=limits, transport=transport, axes=scales, clock=clock, poll_s=poll_s,
                         busy_rise_window_s=busy_rise_window_s)
        self.wiring = dict(wiring)
        self.resolutions = {a: DEFAULT_RESOLUTION for a in wiring} | (resolutions or {})

    def _do_init(self) -> None:
        """Check each axis's microstep `resolution` against the one its um_per_microstep was given for."""
        for axis, wire in self.wiring.items():
            try:
                reply = self._exchange(wire, "get resolution", idempotent=True, check_data=int)
            except DeviceError as exc:
                if not exc.rejected:
                    raise
                continue  # a device without microsteps (encoder units) has no such setting
            if int(reply.data) != self.resolutions[axis]:
                raise DeviceError(
                    f"stage {self.name!r}: the controller's microstep setting `resolution` is {reply.data} on axis "
                    f"{axis}, but axes.{axis}.um_per_microstep is given for {self.resolutions[axis]} "
                    f"(axes.{axis}.microstep_resolution); refusing to connect", device=self.name, field=f"axes.{axis}")

    def _exchange(self, wire: ZaberAxis, words: str, *, idempotent: bool, check_data=None) -> ZaberReply:
        command = f"/{wire.address} {wire.number}" + (f" {words}" if words else "")

        def parse(line: str) -> ZaberReply:
            reply = parse_zaber_reply(line=line)
            if (reply.address, reply.axis) != (wire.address, wire.number):
                raise ValueError(f"reply {line!r} is not from {wire.address} {wire.number}")
            if not reply.accepted:
                raise DeviceError(f"stage {self.name!r}: Zaber rejected {command!r}: {reply.data}",
                                  device=self.name, rejected=True)
            if check_data is not None:
                check_data(reply.data)  # a garbled value raises ValueError inside the retry
            return reply

        reply = self.transport.query(command, idempotent=idempotent, parse=parse, skip=_is_message)
        if reply.warning in ORIGIN_LOST_FLAGS and not self._homing and self.snapshot().homing_required is None:
            self.require_homing(reason=f"Zaber device {wire.address} axis {wire.number} reports warning "
                                       f"{reply.warning} ({ORIGIN_LOST_FLAGS[reply.warning]}): it restarted "
                                       "and its origin is lost")
        if reply.busy and words.startswith(("move", "home")):
            self._note_busy()
        return reply

    def _devices(self) -> list[ZaberAxis]:
        """Return one whole-device address (axis 0) per controller on the chain."""
        return [ZaberAxis(a, 0) for a in sorted({w.address for w in self.wiring.values()})]

    def _do_position(self) -> Position:
        native = {}
        for axis, wire in self.wiring.items():
            native[axis] = int(self._exchange(wire, "get pos", idempotent=True, check_data=int).data)
        return self._position_from(native)

    def _do_move_abs(self, x_um: float, y_um: float, z_um: float | None) -> None:
        for axis, steps in self._native_targets(x_um=x_um, y_um=y_um, z_um=z_um).items():
            self._send_motion(self._exchange, self.wiring[axis], f"move abs {steps}", idempotent=False)

    def _do_move_rel(self, dx_um: float, dy_um: float, dz_um: float) -> None:
        for axis, steps in self._native_deltas(dx_um=dx_um, dy_um=dy_um, dz_um=dz_um).items():
            self._send_motion(self._exchange, self.wiring[axis], f"move rel {steps}", idempotent=False)

    def _read_busy(self) -> bool:
        return any(self._exchange(dev, "", idempotent=True).busy for dev in self._devices())

    def _do_halt(self) -> None:
        for dev in self._devices():
            self._exchange(dev, "stop", idempotent=False)

    def _do_set_speed(self, speed_um_s: float) -> None:
        for axis, wire in self.wiring.items():
            value = round(speed_um_s / float(self.axes[axis].um_per_unit) * SPEED_UNIT_PER_USTEP_S)
            self._exchange(wire, f"set maxspeed {value}", idempotent=False)

    def _do_home(self) -> None:
        for wire in self.wiring.values():
            self._send_motion(self._exchange, wire, "home", idempotent=False)


def build_zaber_stage(*, config: dict, name: str, limits: StageLimits, clock=None) -> ZaberStage:
    """Build a Zaber stage from a config dict; each axis names `address`, `axis` and `um_per_microstep`."""
    axes = config.get("axes", {"x": {}, "y": {}})
    wiring, scales, resolutions = {}, {}, {}
    for axis in ("x", "y", "z"):
        if axis not in axes:
            continue
        table = axes[axis]
        step = table.get("um_per_microstep", config.get("um_per_microstep"))
        if step is None:
            raise ValidationError(f"axes.{axis}.um_per_microstep is required", field=f"axes.{axis}.um_per_microstep")
        wiring[axis] = ZaberAxis(int(table.get("address", 1)), int(table.get("axis", DEFAULT_AXIS_NUMBERS[axis])))
        scales[axis] = AxisScale(um_per_unit=Fraction(str(step)), sign=parse_axis_sign(table=table, axis=axis))
        resolutions[axis] = int(table.get("microstep_resolution", config.get("microstep_resolution",
                                                                             DEFAULT_RESOLUTION)))
    transport = make_transport(config=config, device=name, command_terminator=COMMAND_TERMINATOR,
                               reply_terminator=REPLY_TERMINATOR, default_baud=DEFAULT_BAUD)
    return ZaberStage(name=name, limits=limits, transport=transport, wiring=wiring, scales=scales, clock=clock,
                      resolutions=resolutions,
                      busy_rise_window_s=float(config.get("busy_rise_window_s", BUSY_RISE_WINDOW_S)))
