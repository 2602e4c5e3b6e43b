"""Micro-Epsilon ILD1420 emulator: ASCII commands ending CR answered echo, lines, `->`; a binary value stream.

While the output is RS422 the emulator sends one 3-byte value (L, M, H with their markers) each time the
line is polled (by the emu:// port's read or the pty host's loop), so its measuring rate is the poll rate
and a reading is never stale. Reference §2 (ILD1420); docs/devices-sensors-cameras.md.
"""

import math
from fractions import Fraction

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers.microepsilon import VALID_MAX, VALID_MIN, convert_um_raw, encode_value
from rigcal.devices.simulated.emulators.base import LineEmulator
from rigcal.devices.simulated.emulators.sensor_signal import SensorSignal

ERROR_RAW = 65535  # what the emulator sends for no target; the manual only says values above 64877 are errors
ERR_UNKNOWN = "E200 Unknown command"  # the emulator's wording; the manual's format is E<ddd> <msg>
ERR_ARGUMENT = "E201 Wrong parameter"
STREAM_FAULTS = ("silent", "lose_byte", "error_value")
MEASRATES_KHZ = ("0.25", "0.5", "1", "2", "4")


class MicroEpsilonEmulator(LineEmulator):
    """An ILD1420 of a given measuring range; the signal is the distance from the start of the range, µm."""

    command_terminators = (b"\r",)

    def __init__(self, *, signal: SensorSignal, range_mm: str = "10.00", model: str = "ILD1420-10",
                 clock=None) -> None:
        super().__init__(clock=clock or SimClock())
        self.signal = signal
        self.range_mm = range_mm
        self.range_um = Fraction(range_mm) * 1000
        self.model = model
        self.output = "RS422"
        self.measrate_khz = "1"
        self.stream_faults: dict[str, int] = {}
        self.sent_values: list[int] = []

    def inject_stream(self, *, kind: str, count: int = 1) -> None:
        """Arm a fault of the value stream for the next `count` values (silent: sends nothing)."""
        if kind not in STREAM_FAULTS:
            raise ValueError(f"unknown stream fault {kind!r}; known: {', '.join(STREAM_FAULTS)}")
        with self._lock:
            self.stream_faults[kind] = self.stream_faults.get(kind, 0) + count

    def clear_faults(self) -> None:
        """Disarm every command and stream fault."""
        with self._lock:
            super().clear_faults()
            self.stream_faults.clear()

    def disconnect(self) -> None:
        """Pull the cable: the line goes dead until reconnect()."""
        with self._lock:
            self.connected = False

    def compute_raw(self, *, distance_um: float) -> int:
        """Return the raw value the sensor sends for a distance (ERROR_RAW out of range)."""
        if not math.isfinite(distance_um):
            return ERROR_RAW
        raw = convert_um_raw(distance_um=distance_um, range_um=self.range_um)
        return raw if VALID_MIN <= raw <= VALID_MAX else ERROR_RAW

    def tick(self) -> bytes:
        """Return the next streamed value (one per poll) while the output is RS422."""
        if self.output != "RS422" or self._take_stream_fault("silent"):
            return b""
        if self._take_stream_fault("error_value"):
            raw = ERROR_RAW
        else:
            raw = self.compute_raw(distance_um=self.signal.sample_um())
        self.sent_values.append(raw)
        frame = encode_value(raw=raw)
        # A lost byte: the M byte vanishes, so the host sees L, H and must resynchronise on the markers.
        return frame[:1] + frame[2:] if self._take_stream_fault("lose_byte") else frame

    def _take_stream_fault(self, kind: str) -> bool:
        left = self.stream_faults.get(kind, 0)
        if left:
            self.stream_faults[kind] = left - 1
        return bool(left)

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return an `E<ddd>` answer (an injected error without a code is E200)."""
        return self._frame(command, [f"E{code} Injected error" if code else ERR_UNKNOWN])

    def handle(self, command: str) -> bytes | None:
        """Answer one command: the echo, its answer lines, the prompt."""
        verb, _, arg = command.strip().partition(" ")
        verb, arg = verb.upper(), arg.strip().upper()
        if verb == "GETINFO" and not arg:
            return self._frame(command, [f"Name: {self.model}", "Serial: 10000001", "Option: 000",
                                         "Article: 4120000", f"Measuring range: {self.range_mm}mm",
                                         "Version: 001.000.000"])
        if verb == "OUTPUT":
            return self._set_or_query(command, arg, ("NONE", "RS422", "ANALOG"), "output")
        if verb == "MEASRATE":
            return self._set_or_query(command, arg, MEASRATES_KHZ, "measrate_khz")
        return self._frame(command, [ERR_UNKNOWN])

    def _set_or_query(self, command: str, arg: str, allowed: tuple[str, ...], attr: str) -> bytes:
        if not arg:
            return self._frame(command, [f"{command.strip().upper()} {getattr(self, attr)}"])
        if arg not in allowed:
            return self._frame(command, [ERR_ARGUMENT])
        setattr(self, attr, arg)
        return self._frame(command, [])

    def _frame(self, command: str, lines: list[str]) -> bytes:
        """Return echo, CR LF, each line with CR LF, then the prompt."""
        return (command + "\r\n" + "".join(line + "\r\n" for line in lines) + "->").encode("ascii")
