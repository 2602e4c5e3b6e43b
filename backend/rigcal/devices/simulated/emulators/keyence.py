"""Keyence DL-RS1A emulator with IL amplifiers: `M0`, `SR`, `ER` byte for byte (reference §2, DL-RS1A).

Values come from one SensorSignal per amplifier (a source callable plus noise); over range prints
`+FFFFFFF`, a resetting amplifier `-99.998` (in its head's format). Faults are the LineEmulator's.
"""

import math
import re

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers.keyence import format_value, get_head_format
from rigcal.devices.simulated.emulators.base import LineEmulator
from rigcal.devices.simulated.emulators.sensor_signal import SensorSignal

_DATA_VALUES = ("037", "038")  # P.V. and R.V.; the emulator has no hold or offset, so both are the reading


class KeyenceEmulator(LineEmulator):
    """A DL-RS1A with one IL amplifier per signal (ids 00, 01, …), all with the same head."""

    command_terminators = (b"\r", b"\n")  # the unit accepts CR or CR+LF

    def __init__(self, *, signals: list[SensorSignal], head: str = "IL-065", range_um: float | None = None,
                 clock=None) -> None:
        super().__init__(clock=clock or SimClock())
        self.format = get_head_format(head=head)
        self.head = head
        self.signals = list(signals)
        # Beyond this the amplifier shows over range; by default what its format prints, short of the reset value.
        self.range_um = range_um if range_um is not None else self.format.limit_um - 2 * self.format.step_um
        self.resetting: set[int] = set()

    def disconnect(self) -> None:
        """Pull the cable: the line goes silent until reconnect()."""
        with self._lock:
            self.connected = False

    def print_value(self, *, amplifier: int) -> str:
        """Return an amplifier's P.V. as the unit prints it."""
        if amplifier in self.resetting:
            return self.format.resetting
        value_um = self.signals[amplifier].sample_um()
        if not math.isfinite(value_um) or abs(value_um) > self.range_um:
            return "-FFFFFFF" if value_um < 0 else "+FFFFFFF"
        return format_value(value_um=value_um, head=self.head)

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return `ER,<cmd>,<nn>` (an injected error without a code is a communication error, 29)."""
        return f"ER,{command.split(',')[0][:2]},{code or '29'}\r\n".encode()

    def handle(self, command: str) -> bytes | None:
        """Answer one command."""
        fields = command.strip().split(",")
        name = fields[0].upper()
        if name == "M0":
            if len(fields) != 1:
                return self.error_reply(name, "21")
            values = ",".join(self.print_value(amplifier=i) for i in range(len(self.signals)))
            return f"M0,{values}\r\n".encode()
        if name == "SR":
            return self._read_one(fields)
        return self.error_reply(name, "00")

    def _read_one(self, fields: list[str]) -> bytes:
        """Answer `SR,<id2>,<data3>` with `SR,<id>,<data>,<value>`."""
        if len(fields) != 3:
            return self.error_reply("SR", "21")
        ident, data = fields[1], fields[2]
        if not (re.fullmatch(r"\d{2}", ident) and re.fullmatch(r"\d{3}", data)):
            return self.error_reply("SR", "22")
        if int(ident) >= len(self.signals):
            return self.error_reply("SR", "65")
        if data not in _DATA_VALUES:
            return self.error_reply("SR", "22")  # other data numbers are not emulated
        return f"SR,{ident},{data},{self.print_value(amplifier=int(ident))}\r\n".encode()
