"""Put any byte emulator on a line: in process (`emu://<name>`) or on a pseudo-terminal (a tty path)."""

from collections.abc import Callable
from dataclasses import dataclass

from rigcal.devices.simulated.emulators.base import ByteEmulator
from rigcal.devices.simulated.emulators.pty_host import PtyHost
from rigcal.devices.simulated.emulators.registry import register_emulator, unregister_emulator

LINES = ("emu", "pty")


@dataclass(frozen=True)
class ServedEmulator:
    """Where a driver finds the emulator (`url`), and how to take it off the line again (`stop`)."""

    url: str
    stop: Callable[[], None]


def serve_emulator(*, emulator: ByteEmulator, over: str, name: str) -> ServedEmulator:
    """Serve an emulator over `emu` (registered as name) or `pty` (a host thread on a new pty)."""
    if over == "emu":
        url = register_emulator(name=name, emulator=emulator)
        return ServedEmulator(url=url, stop=lambda: unregister_emulator(name=name))
    if over == "pty":
        host = PtyHost(emulator=emulator).start()
        return ServedEmulator(url=host.path, stop=host.stop)
    raise ValueError(f"unknown line {over!r}; known: {', '.join(LINES)}")
