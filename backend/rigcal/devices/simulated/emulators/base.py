"""The byte-level emulator contract and a line-oriented base with injectable faults.

An emulator is a byte-in/bytes-out state machine: `feed(data)` takes what the host wrote,
`read_available()` returns what the device has said since (time-driven output, such as Prior's `R` at
the end of a move, appears there once the clock has passed it). `connected` goes False when a
disconnect fault fires; the transports (emu:// and the pty host) then fail every read and write.
Anything with these three members can be served, sensors included.
"""

import threading
from dataclasses import dataclass
from typing import Protocol


class ByteEmulator(Protocol):
    """What the emu:// handler and the pty host need from an emulator."""

    connected: bool

    def feed(self, data: bytes) -> None:
        """Take bytes the host wrote."""

    def read_available(self) -> bytes:
        """Return the bytes the device has sent since the last call."""


FAULT_KINDS = ("no_reply", "garbled", "error", "position_error", "disconnect_mid_move")


@dataclass(frozen=True)
class Fault:
    """A fault armed for the next `count` commands (`disconnect_mid_move`: the next move; `position_error`:
    the next `count` position queries, answered with the protocol's "unknown command" unless `code` says)."""

    kind: str
    count: int = 1
    code: str | None = None


class LineEmulator:
    """A command-per-line device: subclasses turn one command string into reply bytes (or None)."""

    # Bytes that end a host command; subclasses narrow this to what their controller accepts.
    command_terminators: tuple[bytes, ...] = (b"\r", b"\n")
    # The protocol's error code for an unknown command (what a `position_error` fault answers).
    unknown_command_code: str | None = None

    def __init__(self, *, clock) -> None:
        self.clock = clock
        self.connected = True
        self.received = bytearray()
        self.commands: list[str] = []
        self._pending_in = bytearray()
        self._out = bytearray()
        self._faults: list[Fault] = []
        self._disconnect_at_s: float | None = None
        self._lock = threading.RLock()

    def inject(self, fault: Fault) -> None:
        """Arm a fault."""
        if fault.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {fault.kind!r}; known: {', '.join(FAULT_KINDS)}")
        with self._lock:
            self._faults.append(fault)

    def clear_faults(self) -> None:
        """Disarm every fault."""
        with self._lock:
            self._faults.clear()
            self._disconnect_at_s = None

    def reconnect(self) -> None:
        """Plug the cable back in: the line answers again; controller state is kept."""
        with self._lock:
            self.connected = True
            self._pending_in.clear()
            self._out.clear()

    def feed(self, data: bytes) -> None:
        """Take host bytes; each complete command is handled in order."""
        with self._lock:
            self._check_disconnect()
            if not self.connected:
                return
            self.received += data
            self._pending_in += data
            for command in self._split_commands():
                self.commands.append(command)
                self._answer(command)

    def read_available(self) -> bytes:
        """Return the bytes sent since the last call (after any output the clock has made due)."""
        with self._lock:
            self._check_disconnect()
            if not self.connected:
                return b""
            self._out += self.tick()
            out, self._out = bytes(self._out), bytearray()
            return out

    def tick(self) -> bytes:
        """Return output that time has made due (none by default)."""
        return b""

    def handle(self, command: str) -> bytes | None:
        """Return the reply bytes to one command (None: the device says nothing)."""
        raise NotImplementedError

    def error_reply(self, command: str, code: str | None) -> bytes:
        """Return the protocol's error reply for an injected error fault."""
        raise NotImplementedError

    def is_move(self, command: str) -> bool:
        """Return whether a command starts motion (for the mid-move disconnect)."""
        return False

    def is_position_query(self, command: str) -> bool:
        """Return whether a command asks for a position (for the `position_error` fault)."""
        return False

    def move_end_s(self) -> float:
        """Return when the motion in progress ends."""
        return self.clock.now_s()

    def _split_commands(self) -> list[str]:
        commands: list[str] = []
        while True:
            ends = [(self._pending_in.find(t), t) for t in self.command_terminators]
            ends = [(i, t) for i, t in ends if i >= 0]
            if not ends:
                return commands
            index, term = min(ends)
            raw = bytes(self._pending_in[:index])
            del self._pending_in[:index + len(term)]
            if raw:
                commands.append(raw.decode("ascii", errors="replace"))

    def _answer(self, command: str) -> None:
        # Output the clock made due goes first: it happened before this command arrived.
        self._out += self.tick()
        fault = self._take_fault(command)
        if fault is not None and fault.kind in ("error", "position_error"):
            default = self.unknown_command_code if fault.kind == "position_error" else None
            self._out += self.error_reply(command, fault.code or default)
            return
        reply = self.handle(command)
        if fault is not None and fault.kind == "disconnect_mid_move":
            t0_s = self.clock.now_s()
            self._disconnect_at_s = t0_s + (self.move_end_s() - t0_s) / 2.0
        if reply is None or (fault is not None and fault.kind == "no_reply"):
            return
        if fault is not None and fault.kind == "garbled":
            reply = _garble(reply)
        self._out += reply

    def _take_fault(self, command: str) -> Fault | None:
        if not self._faults:
            return None
        fault = self._faults[0]
        if fault.kind == "disconnect_mid_move" and not self.is_move(command):
            return None
        if fault.kind == "position_error" and not self.is_position_query(command):
            return None
        if fault.count <= 1:
            self._faults.pop(0)
        else:
            self._faults[0] = Fault(fault.kind, fault.count - 1, fault.code)
        return fault

    def _check_disconnect(self) -> None:
        if self._disconnect_at_s is not None and self.clock.now_s() >= self._disconnect_at_s:
            self._disconnect_at_s = None
            self.connected = False


def _garble(reply: bytes) -> bytes:
    """Corrupt a reply the way line noise does: the top bit of every other payload byte flipped.

    Flipping only the top bit can never forge a terminator, so the framing survives and the host
    sees one bad line, as it would after a noise burst.
    """
    body = reply.rstrip(b"\r\n")
    tail = reply[len(body):]
    noisy = bytes(b ^ 0x80 if i % 2 == 0 else b for i, b in enumerate(body)) or b"\xa5"
    return noisy + tail
