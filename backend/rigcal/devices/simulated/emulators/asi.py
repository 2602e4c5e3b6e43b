"""ASI MS-2000 emulator: `cmd\\r` in, `...\\r\\n` out; moves are acknowledged at once and polled with `/`.

Native unit 1 mm / UM (the unit multiplier, 10000 by default: 0.1 µm), speed in mm/s. Errors are exactly
`:N-<n>` (docs/devices.md, "ASI MS-2000").
"""

import re

from rigcal.devices.simulated.emulators.stage_emulator import StageEmulator

DEFAULT_UNITS_PER_MM = 10_000.0
_ARG = re.compile(r"^([A-Za-z])=(.*)$")
ERR_UNKNOWN, ERR_AXIS, ERR_MISSING, ERR_RANGE, ERR_HALTED = "-1", "-2", "-3", "-4", "-21"


class AsiEmulator(StageEmulator):
    """An MS-2000 XY (or XYZ) controller."""

    command_terminators = (b"\r",)
    unknown_command_code = ERR_UNKNOWN

    def __init__(self, *, clock, axes: tuple[str, ...] = ("x", "y"), range_units: float = 250_000.0,
                 speed_mm_s: float = 2.0, stage=None, units_per_mm: float = DEFAULT_UNITS_PER_MM,
                 busy_delay_s: float = 0.0) -> None:
        self.units_per_mm = units_per_mm
        self.default_speed_mm_s = speed_mm_s
        super().__init__(clock=clock, um_per_native={a: 1000.0 / units_per_mm for a in axes},
                         speed_per_s={a: speed_mm_s * units_per_mm for a in axes},
                         range_native={a: (-range_units, range_units) for a in axes}, stage=stage,
                         busy_delay_s=busy_delay_s)
        self.home_units = {a: 0.0 for a in axes}

    def is_move(self, command: str) -> bool:
        """Return whether a command starts motion."""
        return command.split(" ", 1)[0].upper() in ("M", "R", "!")

    def is_position_query(self, command: str) -> bool:
        """Return whether a command is `W <axes>` (`WHERE`)."""
        return command.split(" ", 1)[0].upper() in ("W", "WHERE")

    def on_power_up(self) -> None:
        """A restart reverts the speed to its default (the unit multiplier is kept, as a saved setting)."""
        for axis in self.motion.axes:
            self.motion.speed_per_s[axis] = self.default_speed_mm_s * self.units_per_mm

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return `:N<code>`."""
        return f":N{code or '-5'}\r\n".encode()

    def handle(self, command: str) -> bytes | None:
        """Answer one command."""
        verb, _, rest = command.strip().partition(" ")
        handler = {"/": self._status, "M": self._move_abs, "R": self._move_rel, "W": self._where,
                   "WHERE": self._where, "S": self._speed, "HALT": self._halt, "\\": self._halt, "!": self._home,
                   "V": self._version, "UM": self._units}.get(verb.upper())
        return _reply(ERR_UNKNOWN) if handler is None else handler(rest.split())

    def _status(self, _args: list[str]) -> bytes:
        return b"B\r\n" if self.reported_moving_axes() else b"N\r\n"

    def _targets(self, args: list[str], *, relative: bool) -> dict[str, float] | bytes:
        if not args:
            return _reply(ERR_MISSING)
        targets = {}
        for arg in args:
            match = _ARG.match(arg)
            if match is None:
                return _reply(ERR_MISSING)
            axis = match.group(1).lower()
            if axis not in self.motion.axes:
                return _reply(ERR_AXIS)
            try:
                value = float(match.group(2))
            except ValueError:
                return _reply(ERR_MISSING)
            targets[axis] = value + (self.motion.target(axis) if relative else 0.0)
        if not all(self.is_in_range(a, v) for a, v in targets.items()):
            return _reply(ERR_RANGE)
        return targets

    def _move_abs(self, args: list[str]) -> bytes:
        return self._start(self._targets(args, relative=False))

    def _move_rel(self, args: list[str]) -> bytes:
        return self._start(self._targets(args, relative=True))

    def _start(self, targets: dict[str, float] | bytes) -> bytes:
        if isinstance(targets, bytes):
            return targets
        self.motion.start(targets)
        return b":A\r\n"

    def _where(self, args: list[str]) -> bytes:
        axes = [a.lower() for a in args]
        if not axes:
            return _reply(ERR_MISSING)
        if any(a not in self.motion.axes for a in axes):
            return _reply(ERR_AXIS)
        return (":A " + " ".join(f"{self.motion.position(a):.1f}" for a in axes) + "\r\n").encode()

    def _speed(self, args: list[str]) -> bytes:
        if len(args) == 1 and args[0].endswith("?"):
            axis = args[0][:-1].lower()
            if axis not in self.motion.axes:
                return _reply(ERR_AXIS)
            # The query's value is read from character 5 on, after ":A X=".
            return f":A {axis.upper()}={self.motion.speed_per_s[axis] / self.units_per_mm:.6f}\r\n".encode()
        speeds = {}
        for arg in args:
            match = _ARG.match(arg)
            if match is None or match.group(1).lower() not in self.motion.axes:
                return _reply(ERR_AXIS if match else ERR_MISSING)
            try:
                speeds[match.group(1).lower()] = float(match.group(2)) * self.units_per_mm
            except ValueError:
                return _reply(ERR_MISSING)
        if not speeds:
            return _reply(ERR_MISSING)
        if any(v <= 0 for v in speeds.values()):
            return _reply(ERR_RANGE)
        self.motion.speed_per_s.update(speeds)
        return b":A\r\n"

    def _halt(self, _args: list[str]) -> bytes:
        # A HALT that interrupts a move answers :N-21, which hosts count as success.
        return _reply(ERR_HALTED) if self.motion.halt() else b":A\r\n"

    def _home(self, args: list[str]) -> bytes:
        axes = [a.lower() for a in args] or list(self.motion.axes)
        if any(a not in self.motion.axes for a in axes):
            return _reply(ERR_AXIS)
        self.motion.start({a: self.home_units[a] for a in axes})
        return b":A\r\n"

    def _units(self, args: list[str]) -> bytes:
        # Only the query form (`UM X?`) is emulated: `:A X=<units per mm>`.
        axes = [a[:-1].lower() for a in args if a.endswith("?")]
        if not axes or len(axes) != len(args):
            return _reply(ERR_MISSING)
        if any(a not in self.motion.axes for a in axes):
            return _reply(ERR_AXIS)
        return (":A " + " ".join(f"{a.upper()}={self.units_per_mm:g}" for a in axes) + "\r\n").encode()

    def _version(self, _args: list[str]) -> bytes:
        return b":A Version: USB-9.2p \r\n"


def _reply(code: str) -> bytes:
    return f":N{code}\r\n".encode()
