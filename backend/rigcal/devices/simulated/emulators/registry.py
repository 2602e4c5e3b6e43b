"""Named emulator instances for the in-process `emu://<name>` pyserial URL; protocol-neutral.

`register_emulator(name=..., emulator=...)` also installs the URL handler, so that
`serial.serial_for_url("emu://name")` reaches the emulator through `protocol_emu.Serial`.
"""

import threading

import serial

from rigcal.devices.simulated.emulators.base import ByteEmulator

HANDLER_PACKAGE = "rigcal.devices.simulated.emulators"
_emulators: dict[str, ByteEmulator] = {}
_lock = threading.Lock()


def install_emu_handler() -> None:
    """Teach pyserial the `emu://` scheme (idempotent)."""
    with _lock:
        if HANDLER_PACKAGE not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append(HANDLER_PACKAGE)


def register_emulator(*, name: str, emulator: ByteEmulator) -> str:
    """Register an emulator under a name and return its URL `emu://<name>`."""
    install_emu_handler()
    with _lock:
        if name in _emulators and _emulators[name] is not emulator:
            raise ValueError(f"an emulator is already registered as {name!r}")
        _emulators[name] = emulator
    return f"emu://{name}"


def unregister_emulator(*, name: str) -> None:
    """Forget a registered emulator (ports already open keep theirs)."""
    with _lock:
        _emulators.pop(name, None)


def find_emulator(*, name: str) -> ByteEmulator:
    """Return the emulator registered under a name, or raise KeyError."""
    with _lock:
        return _emulators[name]
