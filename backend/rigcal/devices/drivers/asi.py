"""ASI MS-2000 driver: `cmd\\r` → `:A...\\r\\n`; moves are acknowledged at once, then `/` is polled (N/B).

Native unit: 1 mm / UM, read per axis at connect (`UM X?`; factory 10000, i.e. 0.1 µm; firmware without
UM has that unit fixed); speed in mm/s. Sources for every command: docs/devices.md.
"""

import re
from fractions import Fraction
from typing import Any

from rigcal.devices.drivers.base import BUSY_RISE_WINDOW_S, AxisScale, SerialStage, make_transport, parse_axis_sign
from rigcal.devices.errors import DeviceError
from rigcal.devices.interfaces import Position, StageLimits
from rigcal.devices.transport import SerialTransport
from rigcal.errors import ValidationError

UM_PER_UNIT = Fraction(1, 10)
DEFAULT_UNITS_PER_MM = Fraction(10_000)
ERROR_TEXT = {"-1": "unknown command", "-2": "unrecognized axis parameter", "-3": "missing parameters",
              "-4": "parameter out of range", "-5": "operation failed", "-6": "undefined error",
              "-7": "invalid card address", "-21": "halted by HALT"}


COMMAND_TERMINATOR, REPLY_TERMINATOR, DEFAULT_BAUD = b"\r", b"\r\n", 9600


class AsiStage(SerialStage):
    """An ASI MS-2000 XY stage, with Z when the axes config names z."""

    def __init__(self, *, name: str, limits: StageLimits, transport: SerialTransport,
                 signs: dict[str, int] | None = None, clock=None, poll_s: float = 0.01,
                 busy_rise_window_s: float = BUSY_RISE_WINDOW_S) -> None:
        signs = signs or {"x": 1, "y": 1}
        if limits.z is not None and "z" not in signs:
            signs = {**signs, "z": 1}
        # The factory unit until connect reads each axis's UM (an unconnected stage converts nothing).
        axes = {a: AxisScale(um_per_unit=UM_PER_UNIT, sign=s) for a, s in signs.items()}
        super().__init__(name=name, limits=limits, transport=transport, axes=axes, clock=clock, poll_s=poll_s,
                         busy_rise_window_s=busy_rise_window_s)

    def _check(self, reply: str, *, command: str) -> str:
        """Return an `:A` reply's payload; `:N-<n>` becomes DeviceError with the code and its meaning."""
        if reply.startswith(":N"):
            code = reply[2:].strip()
            raise DeviceError(f"stage {self.name!r}: ASI replied :N{code} ({ERROR_TEXT.get(code, 'unknown code')}) "
                              f"to {command!r}", device=self.name, rejected=True)
        if not reply.startswith(":A"):
            raise ValueError(f"stage {self.name!r}: unexpected ASI reply {reply!r} to {command!r}")
        return reply[2:].strip()

    def _command(self, command: str) -> str:
        # Commands that change state are sent once: a lost acknowledgement is a fault, not a retry.
        return self.transport.query(command, idempotent=False, parse=lambda r: self._check(r, command=command))

    def _query(self, command: str, parse) -> Any:
        return self.transport.query(command, idempotent=True,
                                    parse=lambda r: parse(self._check(r, command=command)))

    def _do_init(self) -> None:
        """Read each axis's unit multiplier (`UM <axis>?`, units per mm) and convert with it exactly."""
        for axis, scale in self.axes.items():
            units_per_mm = self._read_units_per_mm(axis)
            self.axes[axis] = AxisScale(um_per_unit=Fraction(1000) / units_per_mm, sign=scale.sign)

    def _read_units_per_mm(self, axis: str) -> Fraction:
        command = f"UM {axis.upper()}?"

        def parse(reply: str) -> Fraction:
            if reply.startswith(":N"):
                self._check(reply, command=command)
            # `:A X=10000`; some firmware answers setting queries as `:X=10000 A`.
            match = re.search(rf"{axis.upper()}=\s*([-+]?[0-9]*\.?[0-9]+)", reply)
            if match is None:
                raise ValueError(f"no {axis.upper()}= value in {reply!r}")
            return Fraction(match.group(1))

        try:
            units_per_mm = self.transport.query(command, idempotent=True, parse=parse)
        except DeviceError as exc:
            if not exc.rejected:
                raise
            return DEFAULT_UNITS_PER_MM  # firmware without UM: its unit is the fixed 0.1 µm
        if units_per_mm <= 0:
            raise DeviceError(f"stage {self.name!r}: the controller's unit setting UM {axis.upper()}={units_per_mm} "
                              "(units per mm) is not positive; refusing to connect", device=self.name)
        return units_per_mm

    def _do_position(self) -> Position:
        names = [a.upper() for a in self.axes]
        command = "W " + " ".join(names)

        def parse(payload: str) -> dict[str, str]:
            fields = payload.split()
            if len(fields) != len(names):
                raise ValueError(f"expected {len(names)} positions in {payload!r}")
            for f in fields:
                float(f)  # a garbled number raises ValueError, and an idempotent query retries
            return dict(zip(self.axes, fields))

        return self._position_from(self._query(command, parse))

    def _do_move_abs(self, x_um: float, y_um: float, z_um: float | None) -> None:
        targets = self._native_targets(x_um=x_um, y_um=y_um, z_um=z_um)
        self._send_motion(self._command, "M " + " ".join(f"{a.upper()}={v}" for a, v in targets.items()))

    def _do_move_rel(self, dx_um: float, dy_um: float, dz_um: float) -> None:
        deltas = self._native_deltas(dx_um=dx_um, dy_um=dy_um, dz_um=dz_um)
        if deltas:
            self._send_motion(self._command, "R " + " ".join(f"{a.upper()}={v}" for a, v in deltas.items()))

    def _read_busy(self) -> bool:
        def parse(reply: str) -> bool:
            if reply not in ("N", "B"):
                raise ValueError(f"status reply {reply!r} is neither N nor B")
            return reply == "B"

        return self.transport.query("/", idempotent=True, parse=parse)

    def _do_halt(self) -> None:
        def parse(reply: str) -> None:
            # :N-21 means "halted a move", which is what was asked for.
            if reply != ":N-21":
                self._check(reply, command="HALT")

        self.transport.query("HALT", idempotent=False, parse=parse)

    def _do_set_speed(self, speed_um_s: float) -> None:
        speed_mm_s = speed_um_s / 1000.0
        self._command("S " + " ".join(f"{a.upper()}={speed_mm_s:.6f}" for a in self.axes))

    def read_speed_um_s(self) -> dict[str, float]:
        """Return each axis's speed setting in µm/s (`S X?` → `:A X=<mm/s>`)."""
        return {a: self._call(self._query, f"S {a.upper()}?", lambda p: float(p.split("=", 1)[1]) * 1000.0)
                for a in self.axes}

    def _do_home(self) -> None:
        self._send_motion(self._command, "! " + " ".join(a.upper() for a in self.axes))


def build_asi_stage(*, config: dict, name: str, limits: StageLimits, clock=None) -> AsiStage:
    """Build an ASI stage from a config dict (`port`, `baud`, `axes` with signs; z when limits have z)."""
    axes = config.get("axes", {"x": {}, "y": {}})
    signs = {a: parse_axis_sign(table=axes.get(a, {}), axis=a) for a in ("x", "y", "z") if a in axes}
    if "z" in signs and limits.z is None:
        raise ValidationError("axes.z is configured but the limits have no z", field="axes.z")
    transport = make_transport(config=config, device=name, command_terminator=COMMAND_TERMINATOR,
                               reply_terminator=REPLY_TERMINATOR, default_baud=DEFAULT_BAUD)
    return AsiStage(name=name, limits=limits, transport=transport, signs=signs, clock=clock,
                    busy_rise_window_s=float(config.get("busy_rise_window_s", BUSY_RISE_WINDOW_S)))
