"""How a move ends, through each driver on its emulator: halted short (`reached: false`, where it stopped) or
failed on the line (`may_have_moved` says whether the stage could have left)."""

import pytest

from rigcal.devices.errors import DeviceError, MoveInterrupted
from rigcal.devices.simulated.emulators.base import Fault
from tests.devices.drivers.conftest import DRIVERS, CallingClock, build_case


def _halted_case(request, driver: str):
    clock = CallingClock(at_s=0.3)
    case = build_case(kind=f"{driver}-emu", request=request, clock=clock)
    clock.on_time = case.stage.halt  # a halt from "another client", in the middle of the wait
    return case


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_halted_move_reports_not_reached_and_where_it_stopped(request, driver):
    case = _halted_case(request, driver)
    outcome = case.stage.move_abs(x_um=4000.0, y_um=0.0, must_reach=False)
    assert outcome is not None and outcome.halted and not outcome.reached
    stopped_x_um = case.native(axis="x") * float(case.resolution_um)
    assert 0.0 < outcome.position.x_um < 4000.0
    assert outcome.position.x_um == pytest.approx(stopped_x_um, abs=float(case.resolution_um))
    assert outcome.to_dict()["miss_um"] == pytest.approx(4000.0 - outcome.position.x_um)
    assert case.stage.snapshot().last_move == outcome and not case.stage.snapshot().moving
    assert case.stage.fault is None


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_halted_move_that_must_reach_raises_with_its_outcome(request, driver):
    case = _halted_case(request, driver)
    with pytest.raises(MoveInterrupted, match="was halted") as err:
        case.stage.move_abs(x_um=4000.0, y_um=0.0)
    assert err.value.outcome["reached"] is False and err.value.outcome["halted"] is True
    assert 0.0 < err.value.outcome["position"]["x_um"] < 4000.0


def test_a_line_lost_during_the_move_may_have_moved(driver_case):
    driver_case.emulator.inject(Fault("disconnect_mid_move"))
    with pytest.raises(DeviceError) as err:
        driver_case.stage.move_abs(x_um=2000.0, y_um=0.0)
    assert err.value.may_have_moved is True


@pytest.mark.parametrize("kind", ["no_reply", "garbled"])
def test_a_move_whose_acknowledgement_is_lost_may_have_moved(emu_case, kind):
    emu_case.emulator.inject(Fault(kind, count=2 if emu_case.driver == "prior" else 1))
    with pytest.raises(DeviceError) as err:
        emu_case.stage.move_abs(x_um=300.0, y_um=0.0)
    assert err.value.may_have_moved is True, "the move's bytes were out: it may have started"


def test_a_move_the_controller_refused_did_not_move(emu_case):
    emu_case.emulator.inject(Fault("error", code={"asi": "-4", "prior": "8", "zaber": "BADDATA"}[emu_case.driver]))
    with pytest.raises(DeviceError) as err:
        emu_case.stage.move_abs(x_um=300.0, y_um=0.0)
    assert err.value.may_have_moved is False
    assert emu_case.native(axis="x") == 0


def test_a_move_refused_on_its_second_axis_may_have_moved_on_the_first(request):
    # Zaber moves each axis with a command of its own: x goes, y is refused.
    case = build_case(kind="zaber-emu", request=request)
    case.emulator.range_native["y"] = (-10, 10)
    with pytest.raises(DeviceError, match="BADDATA") as err:
        case.stage.move_abs(x_um=300.0, y_um=300.0)
    assert err.value.may_have_moved is True
    case.clock.advance_s(1.0)
    assert case.native(axis="x") != 0


def test_a_move_on_a_dead_line_before_any_byte_did_not_move(emu_case):
    emu_case.stage.transport.close()  # the port is gone before the move: nothing can be written
    with pytest.raises(DeviceError) as err:
        emu_case.stage.move_abs(x_um=300.0, y_um=0.0)
    assert err.value.may_have_moved is False
