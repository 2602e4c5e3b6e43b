"""The serial transport and the two ways to reach an emulator: emu:// in process and a pseudo-terminal."""

import os

import pytest
import serial

from rigcal.devices.clock import SimClock
from rigcal.devices.simulated.emulators.asi import AsiEmulator
from rigcal.devices.simulated.emulators.base import Fault
from rigcal.devices.simulated.emulators.pty_host import PtyHost
from rigcal.devices.simulated.emulators.serve import serve_emulator
from rigcal.devices.transport import SerialTransport


def asi_line(request, *, over: str = "emu"):
    """Return (transport, emulator) for an ASI emulator on a line."""
    emulator = AsiEmulator(clock=SimClock())
    served = serve_emulator(emulator=emulator, over=over, name=f"transport-{over}-{id(emulator)}")
    request.addfinalizer(served.stop)
    transport = SerialTransport(url=served.url, baud=9600, device="asi-test", command_terminator=b"\r",
                                reply_terminator=b"\r\n", reply_timeout_s=0.1, query_retries=2)
    transport.open()
    request.addfinalizer(transport.close)
    return transport, emulator


@pytest.mark.parametrize("over", ["emu", "pty"])
def test_query_frames_the_command_and_strips_the_reply_terminator(request, over):
    transport, emulator = asi_line(request, over=over)
    assert transport.query("W X Y", idempotent=True) == ":A 0.0 0.0"
    assert bytes(emulator.received) == b"W X Y\r"


def test_a_timeout_names_the_device_and_the_command(request):
    transport, emulator = asi_line(request)
    emulator.inject(Fault("no_reply", count=1))
    with pytest.raises(TimeoutError, match=r"asi-test: no reply to 'M X=1' on emu://"):
        transport.query("M X=1", idempotent=False)
    assert emulator.commands == ["M X=1"], "a command that is not idempotent is sent once"


def test_retries_are_bounded_and_only_for_idempotent_queries(request):
    transport, emulator = asi_line(request)
    emulator.inject(Fault("no_reply", count=5))
    with pytest.raises(TimeoutError):
        transport.query("/", idempotent=True)
    assert emulator.commands == ["/"] * 3, "1 try + query_retries"


def test_a_rejected_parse_counts_as_garbled_and_is_retried(request):
    transport, emulator = asi_line(request)
    def parse_status(reply: str) -> bool:
        if reply not in ("N", "B"):
            raise ValueError(f"not a status: {reply!r}")
        return reply == "B"

    emulator.inject(Fault("garbled", count=1))
    assert transport.query("/", idempotent=True, parse=parse_status) is False
    assert emulator.commands == ["/", "/"]


def test_unknown_emulator_name_is_refused_at_open():
    with pytest.raises(serial.SerialException, match="no emulator registered"):
        SerialTransport(url="emu://nobody-here", baud=9600, device="x", command_terminator=b"\r",
                        reply_terminator=b"\r").open()


def test_reopen_after_a_disconnect_and_close_of_a_dead_port_never_raises(request):
    transport, emulator = asi_line(request)
    emulator.connected = False
    with pytest.raises(serial.SerialException):
        transport.query("/", idempotent=True)
    transport.close()
    emulator.reconnect()
    transport.reopen()
    assert transport.query("/", idempotent=True) == "N"


def test_pty_host_disconnect_fails_reads_and_stop_releases_thread_and_fds():
    emulator = AsiEmulator(clock=SimClock())
    host = PtyHost(emulator=emulator).start()
    transport = SerialTransport(url=host.path, baud=9600, device="asi-pty", command_terminator=b"\r",
                                reply_terminator=b"\r\n", reply_timeout_s=0.5)
    transport.open()
    assert transport.query("/", idempotent=True) == "N"
    emulator.connected = False
    with pytest.raises((serial.SerialException, OSError)):
        for _ in range(50):  # the host notices within one poll and closes the master
            transport.query("/", idempotent=False)
    transport.close()
    master, slave, thread = host._master, host._slave, host._thread
    host.stop()
    assert not thread.is_alive()
    for fd in (master, slave):
        if fd is not None:
            with pytest.raises(OSError):
                os.fstat(fd)
