"""Prior ProScan III emulator: `cmd\\r` in, `...\\r` out; a move answers `R` only when it ends.

Standard mode (`COMP 0`): moves queue (up to 100, then `E,18`); queries and settings answer at once;
set commands answer `0` even with invalid arguments. Arguments may be separated by comma, space, tab,
semicolon or colon (hardware-protocols §1.3; docs/devices.md).
"""

import re
from fractions import Fraction

from rigcal.devices.simulated.emulators.stage_emulator import StageEmulator

# Error numbers: the shape `E,<n>` and 18 (queue full) are documented; 4, 5 and 8 are the emulator's
# stand-ins for "parse error", "unknown command" and "out of range" (the driver never relies on them).
ERR_PARSE, ERR_UNKNOWN, ERR_RANGE, ERR_QUEUE_FULL = 4, 5, 8, 18
QUEUE_DEPTH = 100
_SEPARATORS = re.compile(r"[ ,\t;:]+")
_AXIS_BITS = {"x": 1, "y": 2, "z": 4}


class PriorEmulator(StageEmulator):
    """A ProScan III with an XY stage (and optionally a Z drive)."""

    command_terminators = (b"\r",)
    unknown_command_code = str(ERR_UNKNOWN)

    def __init__(self, *, clock, um_per_step: str = "0.04", um_per_step_z: str = "0.1", has_z: bool = False,
                 range_steps: float = 500_000.0, max_speed_steps_s: float = 50_000.0, stage=None,
                 busy_delay_s: float = 0.0) -> None:
        axes = ("x", "y", "z") if has_z else ("x", "y")
        self.resolution = {"x": um_per_step, "y": um_per_step, "z": um_per_step_z}
        super().__init__(clock=clock, um_per_native={a: float(Fraction(self.resolution[a])) for a in axes},
                         speed_per_s={a: max_speed_steps_s for a in axes},
                         range_native={a: (-range_steps, range_steps) for a in axes}, stage=stage,
                         busy_delay_s=busy_delay_s)
        self.max_speed_steps_s = max_speed_steps_s
        self.speed_percent = 100
        self.compatibility = 1
        self._queue: list[dict[str, float]] = []
        self._active = False

    def is_move(self, command: str) -> bool:
        """Return whether a command starts motion."""
        return _SEPARATORS.split(command.strip())[0].upper() in ("G", "GR", "U", "D", "SIS")

    def is_position_query(self, command: str) -> bool:
        """Return whether a command is `PX`, `PY` or `PZ`."""
        return _SEPARATORS.split(command.strip())[0].upper() in ("PX", "PY", "PZ")

    def on_power_up(self) -> None:
        """A restart forgets the queue and the moves in it, and reverts speed and compatibility mode."""
        self._queue.clear()
        self._active = False
        self.compatibility = 1
        self.speed_percent = 100
        for axis in self.motion.axes:
            self.motion.speed_per_s[axis] = self.max_speed_steps_s

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return `E,<n>`."""
        return f"E,{code or ERR_RANGE}\r".encode()

    def tick(self) -> bytes:
        """Emit `R` for every move the clock has finished, and start the next queued one."""
        out = b""
        while self._active and not self.motion.find_moving_axes():
            out += b"" if self._lose_reply() else b"R\r"
            if self._queue:
                self.motion.start(self._queue.pop(0), t0_s=self.motion.end_s())
            else:
                self._active = False
        return out

    def _lose_reply(self) -> bool:
        """Let an armed no_reply fault swallow a due `R` too: a late reply can be lost on the line as well."""
        if self._faults and self._faults[0].kind == "no_reply":
            self._take_fault("R")
            return True
        return False

    def handle(self, command: str) -> bytes | None:
        """Answer one command (moves answer later, from tick)."""
        verb, *args = _SEPARATORS.split(command.strip())
        handler = {"COMP": self._comp, "G": self._goto, "GR": self._goto_rel, "U": self._z_up,
                   "D": self._z_down, "PX": self._pos, "PY": self._pos, "PZ": self._pos, "$": self._busy,
                   "SMS": self._speed, "K": self._halt, "SIS": self._home, "RES": self._resolution,
                   "?": self._info}.get(verb.upper())
        if handler is None:
            return _error(ERR_UNKNOWN)
        try:
            return handler(verb.upper(), args)
        except ValueError:
            return _error(ERR_PARSE)

    def _comp(self, _verb: str, args: list[str]) -> bytes:
        if args:
            self.compatibility = int(args[0])
            return b"0\r"
        return f"{self.compatibility}\r".encode()

    def _queue_move(self, targets: dict[str, float]) -> bytes | None:
        if not all(self.is_in_range(a, v) for a, v in targets.items()):
            return _error(ERR_RANGE)
        if len(self._queue) >= QUEUE_DEPTH:
            return _error(ERR_QUEUE_FULL)
        if self._active:
            self._queue.append(targets)
        else:
            self.motion.start(targets)
            self._active = True
        return None

    def _last_target(self, axis: str) -> float:
        for targets in reversed(self._queue):
            if axis in targets:
                return targets[axis]
        return self.motion.target(axis)

    def _goto(self, _verb: str, args: list[str]) -> bytes | None:
        if len(args) < 2:
            return _error(ERR_PARSE)
        names = [a for a in ("x", "y", "z") if a in self.motion.axes][:len(args)]
        return self._queue_move({a: float(int(v)) for a, v in zip(names, args)})

    def _goto_rel(self, _verb: str, args: list[str]) -> bytes | None:
        if len(args) < 2:
            return _error(ERR_PARSE)
        names = [a for a in ("x", "y", "z") if a in self.motion.axes][:len(args)]
        return self._queue_move({a: self._last_target(a) + int(v) for a, v in zip(names, args)})

    def _z_up(self, _verb: str, args: list[str]) -> bytes | None:
        if "z" not in self.motion.axes or len(args) != 1:
            return _error(ERR_PARSE)
        return self._queue_move({"z": self._last_target("z") + int(args[0])})

    def _z_down(self, _verb: str, args: list[str]) -> bytes | None:
        if "z" not in self.motion.axes or len(args) != 1:
            return _error(ERR_PARSE)
        return self._queue_move({"z": self._last_target("z") - int(args[0])})

    def _pos(self, verb: str, _args: list[str]) -> bytes:
        axis = verb[1].lower()
        if axis not in self.motion.axes:
            return _error(ERR_UNKNOWN)
        return f"{round(self.motion.position(axis))}\r".encode()

    def _busy(self, _verb: str, _args: list[str]) -> bytes:
        mask = sum(_AXIS_BITS[a] for a in self.reported_moving_axes())
        return f"{mask}\r".encode()

    def _speed(self, _verb: str, args: list[str]) -> bytes:
        if not args:
            return f"{self.speed_percent}\r".encode()
        percent = int(args[0])
        if 1 <= percent <= 100:
            self.speed_percent = percent
            for axis in self.motion.axes:
                self.motion.speed_per_s[axis] = self.max_speed_steps_s * percent / 100.0
        return b"0\r"  # the controller says 0 even when it ignored an invalid argument

    def _halt(self, _verb: str, _args: list[str]) -> bytes:
        # K empties the queue; the moves it aborts never answer R, K itself does.
        self._queue.clear()
        self.motion.halt()
        self._active = False
        return b"R\r"

    def _home(self, _verb: str, _args: list[str]) -> bytes | None:
        return self._queue_move({a: 0.0 for a in self.motion.axes})

    def _resolution(self, _verb: str, args: list[str]) -> bytes:
        axis = {"S": "x", "Z": "z"}.get(args[0].upper() if args else "", None)
        if axis is None or axis not in self.motion.axes:
            return _error(ERR_PARSE)
        return f"{self.resolution[axis]}\r".encode()

    def _info(self, _verb: str, _args: list[str]) -> bytes:
        return b"PROSCAN INFORMATION\rDSP_1 IS 4 AXIS STEPPER VERSION 1.00\rEND\r"


def _error(code: int) -> bytes:
    return f"E,{code}\r".encode()
