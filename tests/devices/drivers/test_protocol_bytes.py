"""Exact bytes on the wire: what each driver sends for each command, and what each emulator answers."""

import pytest

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers import build_stage
from rigcal.devices.drivers.zaber import parse_zaber_reply
from rigcal.devices.interfaces import AxisLimits, StageLimits
from rigcal.devices.simulated.emulators.serve import serve_emulator
from tests.devices.drivers.conftest import build_case, make_emulator


def sent_by(case, action) -> bytes:
    """Return the bytes one driver action put on the wire."""
    start = len(case.emulator.received)
    action(case.stage)
    return bytes(case.emulator.received[start:])


def drain(case) -> None:
    """Finish any motion so that polling does not mix into the next action's bytes."""
    case.clock.advance_s(100.0)
    case.stage.wait()


ASI_BYTES = [
    (lambda s: s.move_abs(x_um=1234.5, y_um=10.0, wait=False), b"M X=12345 Y=-100\r"),
    (lambda s: s.move_rel(dx_um=1.0, dy_um=-0.5, wait=False), b"W X Y\rR X=10 Y=5\r"),
    (lambda s: s.position(), b"W X Y\r"),
    (lambda s: s.is_moving(), b"/\r"),
    (lambda s: s.set_speed(speed_um_s=1500.0), b"S X=1.500000 Y=1.500000\r"),
    (lambda s: s.halt(), b"HALT\r"),
    (lambda s: s.read_speed_um_s(), b"S X?\rS Y?\r"),
]
PRIOR_BYTES = [
    (lambda s: s.move_abs(x_um=1234.5, y_um=10.0, wait=False), b"G,30862,-250\r$\r"),
    (lambda s: s.move_rel(dx_um=1.0, dy_um=-0.5, wait=False), b"PX\rPY\rGR,25,12\r$\r"),
    (lambda s: s.position(), b"PX\rPY\r"),
    (lambda s: s.is_moving(), b"$\r"),
    (lambda s: s.set_speed(speed_um_s=1000.0), b"SMS,50\r"),
    (lambda s: s.halt(), b"K\r"),
    (lambda s: s.read_speed_percent(), b"SMS\r"),
]
ZABER_BYTES = [
    (lambda s: s.move_abs(x_um=1234.5, y_um=10.0, wait=False), b"/1 1 move abs 25921\n/1 2 move abs -210\n"),
    (lambda s: s.move_rel(dx_um=1.0, dy_um=0.0, wait=False), b"/1 1 get pos\n/1 2 get pos\n/1 1 move rel 21\n"),
    (lambda s: s.position(), b"/1 1 get pos\n/1 2 get pos\n"),
    (lambda s: s.is_moving(), b"/1 0\n"),
    (lambda s: s.set_speed(speed_um_s=1000.0), b"/1 1 set maxspeed 34402\n/1 2 set maxspeed 34402\n"),
    (lambda s: s.halt(), b"/1 0 stop\n"),
]


@pytest.mark.parametrize("driver,table", [("asi", ASI_BYTES), ("prior", PRIOR_BYTES), ("zaber", ZABER_BYTES)])
def test_each_command_goes_out_byte_for_byte(request, driver, table):
    case = build_case(kind=f"{driver}-emu", request=request)
    for action, expected in table:
        assert sent_by(case, action) == expected
        drain(case)


def test_prior_connect_sets_standard_mode_and_reads_the_resolution(request):
    case = build_case(kind="prior-emu", request=request)
    assert case.emulator.commands[:2] == ["COMP 0", "RES,s"]
    assert case.stage.axes["x"].um_per_unit == case.resolution_um


def exchange(emulator, data: bytes) -> bytes:
    """Feed bytes to an emulator and return its immediate answer."""
    emulator.feed(data)
    return emulator.read_available()


def test_asi_emulator_answers_byte_for_byte():
    clock = SimClock()
    emu = make_emulator(driver="asi", clock=clock)
    assert exchange(emu, b"M X=20000 Y=-100\r") == b":A\r\n"
    assert exchange(emu, b"/\r") == b"B\r\n"
    assert exchange(emu, b"HALT\r") == b":N-21\r\n"
    assert exchange(emu, b"HALT\r") == b":A\r\n"
    assert exchange(emu, b"FOO\r") == b":N-1\r\n"
    assert exchange(emu, b"M Q=5\r") == b":N-2\r\n"
    assert exchange(emu, b"M\r") == b":N-3\r\n"
    assert exchange(emu, b"M X=99999999\r") == b":N-4\r\n"
    assert exchange(emu, b"S X?\r") == b":A X=2.000000\r\n"
    emu.feed(b"R X=10 Y=5\r")
    clock.advance_s(100.0)
    assert exchange(emu, b"/\r") == b":A\r\nN\r\n"
    assert exchange(emu, b"W X Y\r") == b":A 10.0 5.0\r\n", "R moves from where HALT stopped (0, 0)"
    assert exchange(emu, b"W Y\r") == b":A 5.0\r\n"


def test_prior_emulator_answers_a_move_only_when_it_ends():
    clock = SimClock()
    emu = make_emulator(driver="prior", clock=clock)
    assert exchange(emu, b"COMP 0\r") == b"0\r"
    assert exchange(emu, b"G,50000,0\r") == b""  # 2000 µm at 2000 µm/s: R after 1 s
    assert exchange(emu, b"$\r") == b"1\r"
    clock.advance_s(0.5)
    assert exchange(emu, b"PX\r") == b"25000\r"
    clock.advance_s(0.5)
    assert emu.read_available() == b"R\r"
    assert exchange(emu, b"$\r") == b"0\r"
    assert exchange(emu, b"SMS,500\r") == b"0\r", "set commands say 0 even when the argument is invalid"
    assert exchange(emu, b"SMS\r") == b"100\r"
    assert exchange(emu, b"RES,s\r") == b"0.04\r"
    assert exchange(emu, b"XYZZY\r") == b"E,5\r"
    assert exchange(emu, b"G 0;0\r") == b"", "space, semicolon and colon separate arguments too"
    clock.advance_s(10.0)
    assert exchange(emu, b"K\r") == b"R\rR\r", "the finished move's R, then K's own"


def test_prior_emulator_queues_moves_and_answers_each_at_its_end():
    clock = SimClock()
    emu = make_emulator(driver="prior", clock=clock)
    emu.feed(b"G,25000,0\rG,25000,25000\r")  # 0.5 s each, one after the other
    clock.advance_s(0.6)
    assert emu.read_available() == b"R\r"
    assert exchange(emu, b"$\r") == b"2\r"
    clock.advance_s(0.5)
    assert emu.read_available() == b"R\r"
    for _ in range(102):
        emu.feed(b"GR,1,0\r")
    assert emu.read_available() == b"E,18\r", "one move running, a hundred waiting, the next refused"


def test_zaber_emulator_answers_byte_for_byte():
    clock = SimClock()
    emu = make_emulator(driver="zaber", clock=clock)
    assert exchange(emu, b"/1 1 move abs 1000\n") == b"@01 1 OK BUSY -- 0\r\n"
    assert exchange(emu, b"/1 0\r\n") == b"@01 0 OK BUSY -- 0\r\n"
    assert exchange(emu, b"/1 1 move abs 99999999\r") == b"@01 1 RJ BUSY -- BADDATA\r\n"
    clock.advance_s(10.0)
    assert exchange(emu, b"/1 0\n") == b"@01 0 OK IDLE -- 0\r\n"
    assert exchange(emu, b"/1 1 get pos\n") == b"@01 1 OK IDLE -- 1000\r\n"
    assert exchange(emu, b"/1 0 get pos\n") == b"@01 0 OK IDLE -- 1000 0\r\n"
    assert exchange(emu, b"/1 1 move abs ten\n") == b"@01 1 RJ IDLE -- BADDATA\r\n"
    assert exchange(emu, b"/1 1 fly\n") == b"@01 1 RJ IDLE -- BADCOMMAND\r\n"
    assert exchange(emu, b"/1 7 get pos\n") == b"@01 7 RJ IDLE -- BADAXIS\r\n"
    assert exchange(emu, b"/2 1 get pos\n") == b"", "another address: this device stays silent"
    assert exchange(emu, b"/1 0 get system.axiscount\n") == b"@01 0 OK IDLE -- 2\r\n"


def test_zaber_reply_parser_reads_the_fixed_fields_and_message_ids():
    reply = parse_zaber_reply(line="@01 1 12 OK IDLE NI 0")
    assert (reply.address, reply.axis, reply.accepted, reply.busy, reply.warning, reply.data) == \
        (1, 1, True, False, "NI", "0")
    assert parse_zaber_reply(line="@01 0 RJ IDLE -- BADCOMMAND").accepted is False
    for bad in ("#01 0 info", "@01 1 MAYBE IDLE -- 0", "@01 1 OK"):
        with pytest.raises(ValueError):
            parse_zaber_reply(line=bad)


XYZ_LIMITS = StageLimits(x=AxisLimits(-5000.0, 5000.0), y=AxisLimits(-5000.0, 5000.0), z=AxisLimits(-500.0, 500.0))


def xyz_stage(request, *, driver: str, emulator, axes: dict):
    """Return a connected XYZ driver on an emulator in process."""
    served = serve_emulator(emulator=emulator, over="emu", name=f"xyz-{driver}-{id(emulator)}")
    request.addfinalizer(served.stop)
    config = {"driver": driver, "port": served.url, "axes": axes, "reply_timeout_s": 0.15}
    stage = build_stage(config=config, name=f"{driver}-xyz", limits=XYZ_LIMITS, clock=emulator.clock)
    request.addfinalizer(stage.transport.close)
    return stage


@pytest.mark.parametrize("driver", ["asi", "prior"])
def test_z_axis_moves_and_reads_back(request, driver):
    clock = SimClock()
    if driver == "asi":
        emulator = make_emulator(driver="asi", clock=clock, axes=("x", "y", "z"))
        axes = {"x": {}, "y": {}, "z": {"sign": -1}}
    else:
        emulator = make_emulator(driver="prior", clock=clock, has_z=True)
        axes = {"x": {}, "y": {}, "z": {"sign": -1, "um_per_step": "0.1"}}
    stage = xyz_stage(request, driver=driver, emulator=emulator, axes=axes)
    start = len(emulator.received)
    stage.move_abs(x_um=10.0, y_um=20.0, z_um=-12.3, wait=False)
    expected = {"asi": b"M X=100 Y=200 Z=123\r", "prior": b"G,250,500\r$\rPZ\rU,123\r$\r"}[driver]
    assert bytes(emulator.received[start:]) == expected
    stage.wait()
    assert stage.position().z_um == -12.3
    stage.move_rel(dx_um=0.0, dy_um=0.0, dz_um=2.0)
    assert stage.position().z_um == -10.3
    assert emulator.read_native_position("z") == 103


@pytest.mark.parametrize("driver,expected", [("asi", b"! X Y\r"), ("prior", b"SIS\r$\r"),
                                             ("zaber", b"/1 1 home\n/1 2 home\n")])
def test_home_sends_the_homing_command_and_waits_for_it(request, driver, expected):
    case = build_case(kind=f"{driver}-emu", request=request)
    case.stage.move_abs(x_um=300.0, y_um=-200.0)
    start = len(case.emulator.received)
    case.stage.home()
    assert bytes(case.emulator.received[start:]).startswith(expected)
    assert (case.stage.position().x_um, case.stage.position().y_um) == (0.0, 0.0)
