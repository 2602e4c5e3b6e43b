"""What a real controller does that a clean line does not: error answers to queries, a busy flag that rises
late, a restart that loses the origin, a unit setting that is not the default; each on every driver's emulator."""

import pytest

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers import build_stage
from rigcal.devices.drivers.busy_watch import SETTLE_S, MoveWatch
from rigcal.devices.errors import DeviceError, DeviceStateError
from rigcal.devices.interfaces import Position
from rigcal.devices.simulated.emulators.base import Fault
from rigcal.devices.simulated.emulators.serve import serve_emulator
from tests.devices.drivers.conftest import DRIVERS, LIMITS, CallingClock, build_case, driver_config, make_emulator

POSITION_QUERY = {"asi": "W X Y", "prior": "PX", "zaber": "/1 1 get pos"}
UNKNOWN_TEXT = {"asi": ":N-1 (unknown command)", "prior": "E,5", "zaber": "BADCOMMAND"}


def _count(case, command: str) -> int:
    return case.emulator.commands.count(command)


# --- an error answer to a position query is retried like a lost or garbled one -------------------------

def test_one_unknown_command_answer_to_a_position_query_is_retried(emu_case):
    emu_case.emulator.inject(Fault("position_error", count=1))
    here = emu_case.stage.position()
    assert here == Position(x_um=0.0, y_um=0.0)
    assert _count(emu_case, POSITION_QUERY[emu_case.driver]) == 2
    assert emu_case.stage.fault is None


def test_an_error_answer_to_the_position_read_after_a_move_does_not_fail_the_move(emu_case):
    emu_case.stage.move_abs(x_um=300.0, y_um=0.0, wait=False)
    emu_case.emulator.inject(Fault("position_error", count=2))
    emu_case.clock.advance_s(1.0)
    emu_case.stage.wait()
    assert emu_case.stage.position().x_um == pytest.approx(300.0, abs=0.05)
    assert emu_case.stage.fault is None


def test_a_persistent_error_answer_faults_after_the_bounded_retries(emu_case):
    retries = emu_case.stage.transport.query_retries
    emu_case.emulator.inject(Fault("position_error", count=retries + 1))
    with pytest.raises(DeviceError) as err:
        emu_case.stage.position()
    assert UNKNOWN_TEXT[emu_case.driver] in err.value.message
    assert _count(emu_case, POSITION_QUERY[emu_case.driver]) == retries + 1, "bounded: never more attempts"
    assert emu_case.stage.fault is not None
    with pytest.raises(DeviceStateError):
        emu_case.stage.position()


# --- a busy flag that rises late ---------------------------------------------------------------------

@pytest.mark.parametrize("driver", DRIVERS)
@pytest.mark.parametrize("busy_delay_s", [0.05, 0.3, 0.8])
@pytest.mark.parametrize("target_um", [497.0, 3000.0])
def test_a_move_with_a_late_busy_flag_reports_done_only_at_its_target(request, driver, busy_delay_s, target_um):
    # 497 µm takes 0.11-0.25 s at the emulators' speeds: with the later flags, busy never shows at all.
    case = build_case(kind=f"{driver}-emu", request=request, emulator_kwargs={"busy_delay_s": busy_delay_s})
    outcome = case.stage.move_abs(x_um=target_um, y_um=0.0)
    assert outcome is not None and outcome.reached, outcome
    assert outcome.position.x_um == pytest.approx(target_um, abs=0.05)
    assert case.native(axis="x") * float(case.resolution_um) == pytest.approx(target_um, abs=0.05)
    assert case.clock.now_s() >= case.emulator.move_end_s(), "the wait lasted the whole travel"


@pytest.mark.parametrize("driver", DRIVERS)
def test_is_moving_says_moving_while_a_late_flag_has_not_risen(request, driver):
    case = build_case(kind=f"{driver}-emu", request=request, emulator_kwargs={"busy_delay_s": 0.3})
    case.stage.move_abs(x_um=3000.0, y_um=0.0, wait=False)
    case.clock.advance_s(0.1)
    assert case.stage.is_moving()


def test_a_move_the_controller_never_starts_ends_after_the_window_unreached():
    clock = SimClock()
    watch = MoveWatch(target=Position(x_um=500.0, y_um=0.0), sent_s=0.0, halts=0)
    standing = Position(x_um=0.0, y_um=0.0)
    checks = []
    while clock.now_s() < 2.0 and not (checks and checks[-1][1]):
        done = watch.still_means_done(read_position=lambda: standing, now_s=clock.now_s(), halts=0,
                                      window_s=0.5, tolerance_um=0.05)
        checks.append((clock.now_s(), done))
        clock.sleep_s(0.01)
    assert checks[-1][1], "bounded: a controller that never moves does not hold the wait forever"
    assert checks[-1][0] >= 0.5 and checks[-1][0] >= SETTLE_S


def test_a_halt_ends_the_watch_at_once():
    watch = MoveWatch(target=Position(x_um=500.0, y_um=0.0), sent_s=0.0, halts=3)
    assert watch.still_means_done(read_position=lambda: Position(x_um=1.0, y_um=0.0), now_s=0.0, halts=4,
                                  window_s=0.5, tolerance_um=0.05)


# --- a restart (power cycle) loses the origin ----------------------------------------------------------

@pytest.mark.parametrize("driver", DRIVERS)
def test_a_power_cycle_is_detected_and_moves_are_refused_until_homed(request, driver):
    case = build_case(kind=f"{driver}-emu", request=request)
    case.stage.move_abs(x_um=1000.0, y_um=500.0)
    case.emulator.power_cycle()
    case.stage.position()  # the idle poll's read
    reason = case.stage.snapshot().homing_required
    assert reason is not None and "origin is lost" in reason
    sent = len(case.emulator.commands)
    with pytest.raises(DeviceStateError, match="must be homed"):
        case.stage.move_abs(x_um=10.0, y_um=0.0)
    with pytest.raises(DeviceStateError, match="must be homed"):
        case.stage.move_rel(dx_um=10.0, dy_um=0.0)
    assert not [c for c in case.emulator.commands[sent:] if case.emulator.is_move(c)], "nothing was sent to move"
    case.stage.home()
    assert case.stage.snapshot().homing_required is None
    outcome = case.stage.move_abs(x_um=10.0, y_um=0.0)
    assert outcome is not None and outcome.reached


def test_zaber_reports_the_lost_reference_itself_on_any_reply(request):
    case = build_case(kind="zaber-emu", request=request)
    case.emulator.power_cycle()
    case.stage.is_moving()  # only the status poll: the WR flag, not a position, says it
    assert "WR" in (case.stage.snapshot().homing_required or "")


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_restart_while_the_line_was_out_is_found_by_the_read_after_reconnect(request, driver):
    case = build_case(kind=f"{driver}-emu", request=request)
    case.stage.move_abs(x_um=1000.0, y_um=500.0)
    case.emulator.inject(Fault("disconnect_mid_move"))
    with pytest.raises(DeviceError):
        case.stage.move_abs(x_um=2000.0, y_um=500.0)
    case.emulator.power_cycle()
    case.emulator.reconnect()
    case.stage.reconnect()
    case.stage.position()  # what the reconnect service reads back
    assert "origin is lost" in (case.stage.snapshot().homing_required or "")


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_restart_in_the_middle_of_a_move_ends_it_unreached_or_faulted_and_needing_homing(request, driver):
    clock = CallingClock(at_s=1e9)
    case = build_case(kind=f"{driver}-emu", request=request, clock=clock)
    case.stage.move_abs(x_um=1000.0, y_um=500.0)
    clock.at_s, clock.on_time = clock.now_s() + 0.3, case.emulator.power_cycle
    try:
        outcome = case.stage.move_abs(x_um=4000.0, y_um=0.0, must_reach=False)
    except DeviceError:
        # Prior: the restarted controller never answers the move's R; the wait's reply timeout faults it.
        assert driver == "prior" and "end of move" in (case.stage.fault or "")
        case.stage.reconnect()
        case.stage.position()
    else:
        assert outcome is not None and not outcome.reached
    assert "origin is lost" in (case.stage.snapshot().homing_required or "")


@pytest.mark.parametrize("driver", DRIVERS)
def test_moves_and_homing_to_zero_are_not_taken_for_a_restart(request, driver):
    case = build_case(kind=f"{driver}-emu", request=request)
    case.stage.move_abs(x_um=1000.0, y_um=500.0)
    case.stage.move_abs(x_um=0.0, y_um=0.0)
    case.stage.move_abs(x_um=800.0, y_um=-200.0)
    case.stage.home()
    case.stage.position()
    assert case.stage.snapshot().homing_required is None


# --- the controller's unit setting is read, not assumed ------------------------------------------------

def _connect(request, *, driver: str, emulator_kwargs: dict, **config):
    clock = SimClock()
    emulator = make_emulator(driver=driver, clock=clock, **emulator_kwargs)
    served = serve_emulator(emulator=emulator, over="emu", name=f"units-{request.node.name}")
    request.addfinalizer(served.stop)
    stage = build_stage(config=driver_config(driver=driver, url=served.url, **config), name="units",
                        limits=LIMITS, clock=clock)
    request.addfinalizer(stage.transport.close)
    return stage, emulator


def test_asi_reads_its_unit_multiplier_and_converts_with_it(request):
    stage, emulator = _connect(request, driver="asi", emulator_kwargs={"units_per_mm": 1000.0})  # 1 µm units
    assert "UM X?" in emulator.commands and "UM Y?" in emulator.commands
    outcome = stage.move_abs(x_um=1234.56, y_um=-20.0)
    assert emulator.read_native_position("x") == 1235.0  # whole µm, not 12346 tenths
    assert outcome is not None and outcome.position.x_um == 1235.0 and outcome.reached
    assert emulator.stage.position().x_um == pytest.approx(1235.0, abs=1e-6)


def test_asi_firmware_without_a_unit_multiplier_keeps_the_fixed_tenth_of_a_micron(request):
    clock = SimClock()
    emulator = make_emulator(driver="asi", clock=clock)
    emulator.inject(Fault("error", code="-1", count=3))  # UM X? is unknown to this firmware, every time
    served = serve_emulator(emulator=emulator, over="emu", name="asi-no-um")
    request.addfinalizer(served.stop)
    stage = build_stage(config=driver_config(driver="asi", url=served.url), name="no-um", limits=LIMITS, clock=clock)
    request.addfinalizer(stage.transport.close)
    stage.move_abs(x_um=123.4, y_um=0.0)
    assert emulator.read_native_position("x") == 1234.0


def test_zaber_refuses_to_connect_when_the_microstep_resolution_is_not_the_configured_one(request):
    with pytest.raises(DeviceError, match=r"`resolution` is 128 on axis x.*microstep_resolution"):
        _connect(request, driver="zaber", emulator_kwargs={"resolution": 128})


def test_zaber_connects_with_the_resolution_its_config_names(request):
    axes = {"x": {"sign": 1, "um_per_microstep": "0.0238125", "microstep_resolution": 128},
            "y": {"sign": -1, "um_per_microstep": "0.0238125", "microstep_resolution": 128}}
    stage, emulator = _connect(request, driver="zaber", emulator_kwargs={"resolution": 128}, axes=axes)
    outcome = stage.move_abs(x_um=1000.0, y_um=0.0)
    assert outcome is not None and outcome.reached
    assert emulator.stage.position().x_um == pytest.approx(1000.0, abs=0.03)
