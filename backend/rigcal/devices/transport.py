"""A serial line that a driver has: framing, reply timeouts, one lock, bounded retries for idempotent queries.

The transport is protocol-neutral: the command and reply terminators are arguments. Any pyserial URL
works (`/dev/ttyUSB0`, a pseudo-terminal path, `socket://host:port`, the in-process `emu://name`).
"""

import threading
import time
from collections.abc import Callable
from typing import Any

import serial

from rigcal.devices.errors import DeviceError

# Each blocking read waits at most this long, so a deadline is never overrun by more than one slice.
READ_SLICE_S = 0.02


class SerialTransport:
    """One serial line: write a command with its terminator, read one reply up to the reply terminator."""

    def __init__(self, *, url: str, baud: int, device: str, command_terminator: bytes, reply_terminator: bytes,
                 reply_timeout_s: float = 1.0, query_retries: int = 2, encoding: str = "ascii") -> None:
        self.url = url
        self.baud = baud
        self.device = device
        self.command_terminator = command_terminator
        self.reply_terminator = reply_terminator
        self.reply_timeout_s = reply_timeout_s
        self.query_retries = query_retries
        self._encoding = encoding
        self._port: Any = None
        self._buffer = bytearray()
        self.lock = threading.RLock()
        # Commands whose bytes went to the port (a move counted here may have reached the controller).
        self.commands_written = 0

    @property
    def is_open(self) -> bool:
        """Return whether the port is open."""
        return self._port is not None

    def open(self) -> None:
        """Open the port (a no-op when it is open)."""
        with self.lock:
            if self._port is None:
                self._port = serial.serial_for_url(self.url, baudrate=self.baud, timeout=READ_SLICE_S,
                                                   write_timeout=self.reply_timeout_s)
                self._buffer.clear()

    def close(self) -> None:
        """Close the port; closing a dead port never raises."""
        with self.lock:
            port, self._port = self._port, None
            self._buffer.clear()
            if port is not None:
                try:
                    port.close()
                except (OSError, serial.SerialException):
                    pass  # the line is already gone; there is nothing left to release

    def reopen(self) -> None:
        """Close and open the port again (after a disconnect)."""
        with self.lock:
            self.close()
            self.open()

    def write_command(self, command: str) -> None:
        """Send one command with the command terminator."""
        with self.lock:
            port = self._require_open()
            self.commands_written += 1
            port.write(command.encode(self._encoding) + self.command_terminator)

    def read_reply(self, *, command: str, timeout_s: float | None = None,
                   skip: Callable[[str], bool] | None = None) -> str:
        """Return the next reply line without its terminator; lines `skip` accepts are consumed and passed over."""
        with self.lock:
            deadline = time.monotonic() + (self.reply_timeout_s if timeout_s is None else timeout_s)
            while True:
                line = self._read_line(command=command, deadline=deadline)
                if skip is None or not skip(line):
                    return line

    def poll_reply(self, *, skip: Callable[[str], bool] | None = None) -> str | None:
        """Return a complete reply line that has already arrived, or None (never waits a full timeout)."""
        with self.lock:
            port = self._require_open()
            while True:
                waiting = port.in_waiting
                if waiting:
                    self._buffer += port.read(waiting)
                line = self._take_line()
                if line is None:
                    return None
                if skip is None or not skip(line):
                    return line

    def query(self, command: str, *, idempotent: bool, parse: Callable[[str], Any] = str,
              timeout_s: float | None = None, skip: Callable[[str], bool] | None = None) -> Any:
        """Send a command and return `parse(reply)`; only idempotent queries are retried, and boundedly.

        A retry follows a timeout, a reply that `parse` rejects with ValueError (garbled), or the
        controller's own error answer to the query (a DeviceError with `rejected`, e.g. ASI's `:N-1` to
        `W X Y`: a command garbled on its way in reads as unknown to the controller); stale input is
        dropped first so that a late reply is not taken for the next one. Only a persistent failure
        raises. A move is never retried.
        """
        attempts = 1 + (self.query_retries if idempotent else 0)
        with self.lock:
            for attempt in range(attempts):
                try:
                    self.write_command(command)
                    return parse(self.read_reply(command=command, timeout_s=timeout_s, skip=skip))
                except (TimeoutError, ValueError, DeviceError) as exc:
                    if attempt + 1 == attempts or (isinstance(exc, DeviceError) and not exc.rejected):
                        raise
                    self.discard_input()

    def discard_input(self) -> None:
        """Drop every byte received and not yet read."""
        with self.lock:
            self._buffer.clear()
            self._require_open().reset_input_buffer()

    def _require_open(self):
        if self._port is None:
            raise serial.SerialException(f"{self.device}: port {self.url} is not open")
        return self._port

    def _take_line(self) -> str | None:
        end = self._buffer.find(self.reply_terminator)
        if end < 0:
            return None
        raw = bytes(self._buffer[:end])
        del self._buffer[:end + len(self.reply_terminator)]
        # A byte that is not text is a garbled reply: UnicodeDecodeError is a ValueError.
        return raw.decode(self._encoding)

    def _read_line(self, *, command: str, deadline: float) -> str:
        port = self._require_open()
        while True:
            line = self._take_line()
            if line is not None:
                return line
            if time.monotonic() >= deadline:
                partial = bytes(self._buffer)
                raise TimeoutError(f"{self.device}: no reply to {command!r} on {self.url} in time"
                                   + (f" (partial {partial!r})" if partial else ""))
            self._buffer += port.read(max(1, port.in_waiting))
