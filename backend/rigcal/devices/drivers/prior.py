"""Prior ProScan III driver: `cmd\\r` → `...\\r`; a move's `R` arrives only when the move ends.

So a move is sent without reading; the driver counts the `R` replies it owes, and every read passes
over (and counts off) an `R` that arrives between other replies. `_do_wait` polls `$` until the axes
are still; an `R` still owed then is due, and is awaited with the reply timeout. Steps convert to µm
with the controller's own resolution (`RES,s`), read at connect. Sources: docs/devices.md.
"""

from fractions import Fraction

from rigcal.devices.drivers.base import BUSY_RISE_WINDOW_S, AxisScale, SerialStage, make_transport, parse_axis_sign
from rigcal.devices.errors import DeviceError
from rigcal.devices.interfaces import Position, StageLimits
from rigcal.devices.transport import SerialTransport
from rigcal.errors import ValidationError

COMMAND_TERMINATOR, REPLY_TERMINATOR, DEFAULT_BAUD = b"\r", b"\r", 9600


class PriorStage(SerialStage):
    """A ProScan III XY stage, with a Z drive when the limits have z (Z needs its µm per step configured)."""

    def __init__(self, *, name: str, limits: StageLimits, transport: SerialTransport,
                 signs: dict[str, int] | None = None, um_per_step_z: str | None = None,
                 max_speed_um_s: float = 2000.0, clock=None, poll_s: float = 0.01,
                 busy_rise_window_s: float = BUSY_RISE_WINDOW_S) -> None:
        signs = signs or {"x": 1, "y": 1}
        if limits.z is not None:
            if um_per_step_z is None:
                raise ValidationError("a Prior Z drive needs axes.z.um_per_step", field="axes.z.um_per_step")
            signs = {**signs, "z": signs.get("z", 1)}
        # The XY resolution is read from the controller at connect; 1 is a placeholder until then.
        axes = {a: AxisScale(um_per_unit=Fraction(1), sign=s) for a, s in signs.items()}
        if "z" in axes:
            assert um_per_step_z is not None  # z is an axis where the limits have z, checked above
            axes["z"] = AxisScale(um_per_unit=Fraction(um_per_step_z), sign=axes["z"].sign)
        super().__init__(name=name, limits=limits, transport=transport, axes=axes, clock=clock, poll_s=poll_s,
                         busy_rise_window_s=busy_rise_window_s)
        self.max_speed_um_s = max_speed_um_s
        self.pending_r = 0

    def _skip_r(self, line: str) -> bool:
        """Count off a move's late `R` wherever it turns up between other replies."""
        if line == "R":
            self.pending_r = max(0, self.pending_r - 1)
            return True
        return False

    def _check(self, reply: str, *, command: str) -> str:
        if reply.startswith("E,"):
            raise DeviceError(f"stage {self.name!r}: Prior replied {reply} to {command!r}", device=self.name,
                              rejected=True)
        return reply

    def _query(self, command: str, parse=str, *, idempotent: bool = True):
        return self.transport.query(command, idempotent=idempotent, skip=self._skip_r,
                                    parse=lambda r: parse(self._check(r, command=command)))

    def _setting(self, command: str) -> None:
        def parse(reply: str) -> None:
            if reply != "0":
                raise ValueError(f"expected 0 after {command!r}, got {reply!r}")

        self._query(command, parse, idempotent=False)

    def _do_init(self) -> None:
        self.pending_r = 0
        self.transport.discard_input()
        self._setting("COMP 0")
        step = self._query("RES,s", lambda r: Fraction(r.strip()))
        if step <= 0:
            raise ValueError(f"Prior resolution {step} µm per step is not positive")
        for axis in ("x", "y"):
            self.axes[axis] = AxisScale(um_per_unit=step, sign=self.axes[axis].sign)

    def _do_position(self) -> Position:
        native = {a: self._query(f"P{a.upper()}", lambda r: int(r.strip())) for a in self.axes}
        return self._position_from(native)

    def _send_move(self, command: str) -> None:
        """Send a move once; a `$` right behind it proves the controller took it (moves say nothing now)."""
        self._send_motion(self._write_move, command)

    def _write_move(self, command: str) -> None:
        with self.transport.lock:
            self.transport.write_command(command)
            self.pending_r += 1
            self.transport.write_command("$")
            reply = self.transport.read_reply(command=command, skip=self._skip_r)
            if reply.startswith("E,"):
                # An immediate error ahead of the `$` answer is the move's rejection; the answer still comes.
                self.pending_r -= 1
                self.transport.read_reply(command="$", skip=self._skip_r)
                self._check(reply, command=command)
            if int(reply):  # the `$` bitmask; anything else is a garbled line
                self._note_busy()

    def _do_move_abs(self, x_um: float, y_um: float, z_um: float | None) -> None:
        targets = self._native_targets(x_um=x_um, y_um=y_um, z_um=None)
        self._send_move(f"G,{targets['x']},{targets['y']}")
        if z_um is not None:
            here_z = self._query("PZ", lambda r: int(r.strip()))
            self._send_z(self.axes["z"].to_native(um=z_um) - here_z)

    def _do_move_rel(self, dx_um: float, dy_um: float, dz_um: float) -> None:
        deltas = self._native_deltas(dx_um=dx_um, dy_um=dy_um, dz_um=0.0)
        if deltas:
            self._send_move(f"GR,{deltas.get('x', 0)},{deltas.get('y', 0)}")
        if dz_um and "z" in self.axes:
            self._send_z(self.axes["z"].to_native(um=dz_um))

    def _send_z(self, steps: int) -> None:
        if steps:
            self._send_move(f"U,{steps}" if steps > 0 else f"D,{-steps}")

    def _read_busy(self) -> bool:
        return bool(self._query("$", lambda r: int(r.strip())))

    def _finish_still(self) -> bool:
        if self.pending_r:
            # The axes are still and the move is over, so its R is due: wait for it, boundedly.
            self._take_r()
        return self.pending_r > 0

    def _take_r(self) -> None:
        line = self.transport.read_reply(command="(end of move)")
        if not self._skip_r(line):
            self._check(line, command="(end of move)")
            raise ValueError(f"unexpected Prior reply {line!r} while waiting for R")

    def _do_halt(self) -> None:
        with self.transport.lock:
            self.transport.write_command("K")
            reply = self.transport.read_reply(command="K")
            if reply != "R":
                self._check(reply, command="K")
                raise ValueError(f"unexpected Prior reply {reply!r} to 'K'")
            # K aborts every queued move, whose R will never come; a late one is still counted off.
            self.pending_r = 0

    def _do_set_speed(self, speed_um_s: float) -> None:
        percent = round(100.0 * speed_um_s / self.max_speed_um_s)
        if not 1 <= percent <= 100:
            raise ValidationError(f"speed {speed_um_s} µm/s is outside 1-100 % of {self.max_speed_um_s} µm/s",
                                  field="speed_um_s")
        self._setting(f"SMS,{percent}")

    def read_speed_percent(self) -> int:
        """Return the maximum-speed setting in % (`SMS`)."""
        return self._call(self._query, "SMS", lambda r: int(r.strip()))

    def _do_home(self) -> None:
        self._send_move("SIS")


def build_prior_stage(*, config: dict, name: str, limits: StageLimits, clock=None) -> PriorStage:
    """Build a Prior stage from a config dict (`port`, `baud`, `axes` with signs, `max_speed_um_s`)."""
    axes = config.get("axes", {"x": {}, "y": {}})
    signs = {a: parse_axis_sign(table=axes.get(a, {}), axis=a) for a in ("x", "y", "z") if a in axes}
    z_step = axes.get("z", {}).get("um_per_step")
    transport = make_transport(config=config, device=name, command_terminator=COMMAND_TERMINATOR,
                               reply_terminator=REPLY_TERMINATOR, default_baud=DEFAULT_BAUD)
    return PriorStage(name=name, limits=limits, transport=transport, signs=signs,
                      um_per_step_z=None if z_step is None else str(z_step),
                      max_speed_um_s=float(config.get("max_speed_um_s", 2000.0)), clock=clock,
                      busy_rise_window_s=float(config.get("busy_rise_window_s", BUSY_RISE_WINDOW_S)))
