"""Zaber ASCII emulator: `/AA X cmd` ended by CR, LF or both; every reply `@AA X OK|RJ BUSY|IDLE -- data\\r\\n`.

A move answers at once with status BUSY; the host polls (`/1 0`) until IDLE. Positions are microsteps;
`maxspeed` is in microsteps/s × 1.6384 (hardware-protocols §1.6; docs/devices.md).
"""

from fractions import Fraction

from rigcal.devices.simulated.emulators.stage_emulator import StageEmulator

SPEED_UNIT_PER_USTEP_S = 1.6384
DEFAULT_RESOLUTION = 64


class ZaberEmulator(StageEmulator):
    """One Zaber device (address) with numbered axes, e.g. an X-MCB2 driving two linear stages."""

    unknown_command_code = "BADCOMMAND"

    def __init__(self, *, clock, address: int = 1, axes: tuple[str, ...] = ("x", "y"),
                 um_per_microstep: str = "0.047625", limit_min_usteps: int = -500_000, limit_max_usteps: int = 500_000,
                 maxspeed: int = 153_600, stage=None, resolution: int = DEFAULT_RESOLUTION,
                 busy_delay_s: float = 0.0) -> None:
        self.address = address
        self.axis_names = dict(enumerate(axes, start=1))
        # um_per_microstep is at the factory resolution; another resolution divides each step differently.
        self.resolution = resolution
        scale = float(Fraction(um_per_microstep) * DEFAULT_RESOLUTION / resolution)
        self.default_maxspeed = maxspeed
        super().__init__(clock=clock, um_per_native={a: scale for a in axes},
                         speed_per_s={a: maxspeed / SPEED_UNIT_PER_USTEP_S for a in axes},
                         range_native={a: (limit_min_usteps, limit_max_usteps) for a in axes}, stage=stage,
                         busy_delay_s=busy_delay_s)
        # Axes without a reference position (after a restart, until homed): replies carry the WR flag.
        self.unreferenced: set[str] = set()

    def is_move(self, command: str) -> bool:
        """Return whether a command starts motion."""
        words = command.split()
        return any(w in ("move", "home") for w in words)

    def is_position_query(self, command: str) -> bool:
        """Return whether a command is `get pos`."""
        return command.split()[-2:] == ["get", "pos"]

    def on_power_up(self) -> None:
        """A restart loses every axis's reference position (flag WR until homed) and reverts maxspeed."""
        self.unreferenced = set(self.axis_names.values())
        for axis in self.motion.axes:
            self.motion.speed_per_s[axis] = self.default_maxspeed / SPEED_UNIT_PER_USTEP_S

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return a rejection for the command's axis."""
        _addr, axis, _words = _parse(command)
        return self._line(axis or 0, "RJ", code or "BADDATA")

    def handle(self, command: str) -> bytes | None:
        """Answer one command; a command for another address gets no reply."""
        address, axis, words = _parse(command)
        if address is None:
            return self._line(0, "RJ", "BADCOMMAND")
        if address not in (0, self.address):
            return None
        if axis != 0 and axis not in self.axis_names:
            return self._line(axis, "RJ", "BADAXIS")
        if not words:
            return self._line(axis, "OK", "0")
        handler = {"move": self._move, "get": self._get, "set": self._set, "stop": self._stop,
                   "home": self._home}.get(words[0])
        if handler is None:
            return self._line(axis, "RJ", "BADCOMMAND")
        return handler(axis, words[1:])

    def _names(self, axis: int) -> list[str]:
        if axis == 0:
            return list(self.axis_names.values())
        return [self.axis_names[axis]] if axis in self.axis_names else []

    def _busy(self, axis: int) -> bool:
        moving = self.reported_moving_axes()
        return any(name in moving for name in self._names(axis))

    def _line(self, axis: int, flag: str, data: str) -> bytes:
        status = "BUSY" if self._busy(axis) else "IDLE"
        warning = "WR" if self.unreferenced & set(self._names(axis)) else "--"
        return f"@{self.address:02d} {axis} {flag} {status} {warning} {data}\r\n".encode()

    def _move(self, axis: int, words: list[str]) -> bytes:
        if len(words) != 2 or words[0] not in ("abs", "rel"):
            return self._line(axis, "RJ", "BADDATA")
        try:
            value = int(words[1])
        except ValueError:
            return self._line(axis, "RJ", "BADDATA")
        names = self._names(axis)
        targets = {n: value + (self.motion.target(n) if words[0] == "rel" else 0) for n in names}
        if not all(self.is_in_range(n, v) for n, v in targets.items()):
            return self._line(axis, "RJ", "BADDATA")
        self.motion.start(targets)
        return self._line(axis, "OK", "0")

    def _get(self, axis: int, words: list[str]) -> bytes:
        if len(words) != 1:
            return self._line(axis, "RJ", "BADDATA")
        getters = {"pos": lambda n: str(round(self.motion.position(n))),
                   "maxspeed": lambda n: str(round(self.motion.speed_per_s[n] * SPEED_UNIT_PER_USTEP_S)),
                   "limit.min": lambda n: str(int(self.range_native[n][0])),
                   "limit.max": lambda n: str(int(self.range_native[n][1])),
                   "resolution": lambda n: str(self.resolution)}
        if words[0] == "system.axiscount" and axis == 0:
            return self._line(0, "OK", str(len(self.axis_names)))
        getter = getters.get(words[0])
        if getter is None:
            return self._line(axis, "RJ", "BADCOMMAND")
        return self._line(axis, "OK", " ".join(getter(n) for n in self._names(axis)))

    def _set(self, axis: int, words: list[str]) -> bytes:
        if len(words) != 2 or words[0] != "maxspeed":
            return self._line(axis, "RJ", "BADCOMMAND" if len(words) == 2 else "BADDATA")
        try:
            value = int(words[1])
        except ValueError:
            return self._line(axis, "RJ", "BADDATA")
        if value <= 0:
            return self._line(axis, "RJ", "BADDATA")
        for name in self._names(axis):
            self.motion.speed_per_s[name] = value / SPEED_UNIT_PER_USTEP_S
        return self._line(axis, "OK", "0")

    def _stop(self, axis: int, _words: list[str]) -> bytes:
        self.motion.halt(axes=self._names(axis))
        return self._line(axis, "OK", "0")

    def _home(self, axis: int, _words: list[str]) -> bytes:
        # Emulator's choice: the reference counts as found when homing starts (its end is the move's end).
        self.unreferenced -= set(self._names(axis))
        self.motion.start({n: 0.0 for n in self._names(axis)})
        return self._line(axis, "OK", "0")


def _parse(command: str) -> tuple[int | None, int, list[str]]:
    """Split `/AA X words...` into address (None if malformed; 0 = all), axis (0 = all) and words."""
    text = command.strip()
    if not text.startswith("/"):
        return None, 0, []
    tokens = text[1:].split()
    numbers: list[int] = []
    while tokens and tokens[0].isdigit() and len(numbers) < 2:
        numbers.append(int(tokens.pop(0)))
    address = numbers[0] if numbers else 0
    axis = numbers[1] if len(numbers) > 1 else 0
    return address, axis, tokens
