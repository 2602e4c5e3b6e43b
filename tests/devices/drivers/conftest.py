"""Stage cases: every serial driver on its emulator, in process (emu://) and over a pty, and the VirtualStage."""

import itertools
from dataclasses import dataclass
from fractions import Fraction

import pytest

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers import build_stage
from rigcal.devices.interfaces import AxisLimits, Stage, StageLimits
from rigcal.devices.simulated.emulators.asi import AsiEmulator
from rigcal.devices.simulated.emulators.prior import PriorEmulator
from rigcal.devices.simulated.emulators.serve import serve_emulator
from rigcal.devices.simulated.emulators.zaber import ZaberEmulator
from rigcal.devices.simulated.stage import VirtualStage
from rigcal.devices.simulated.truth import StageTruth

LIMITS = StageLimits(x=AxisLimits(-5000.0, 5000.0), y=AxisLimits(-5000.0, 5000.0))
SIGNS = {"x": 1, "y": -1}
# Native resolution of each emulated controller in µm (exact), and its default speed in µm/s.
RESOLUTION_UM = {"asi": Fraction(1, 10), "prior": Fraction("0.04"), "zaber": Fraction("0.047625")}
DRIVERS = ("asi", "prior", "zaber")
_names = itertools.count()


@dataclass
class StageCase:
    """A stage under test, its clock, and (for drivers) the emulator at the other end of its line."""

    kind: str
    stage: Stage
    clock: SimClock
    emulator: object | None = None
    resolution_um: Fraction | None = None

    @property
    def driver(self) -> str:
        """Return the driver name (or "virtual")."""
        return self.kind.split("-")[0]

    def expected_um(self, *, axis: str, target_um: float) -> float:
        """Return where an axis should land: the target rounded once to the native resolution."""
        if self.resolution_um is None:
            return target_um
        return float(round(Fraction(target_um) / self.resolution_um) * self.resolution_um)

    def native(self, *, axis: str) -> float:
        """Return the emulator's own position of an axis, in native units."""
        return self.emulator.read_native_position(axis)

    def sent(self) -> bytes:
        """Return every byte the emulator has received."""
        return bytes(self.emulator.received)


class CallingClock(SimClock):
    """A simulated clock that calls `on_time` once, from inside the waiting driver's sleep, at `at_s`
    (a halt from another client, a controller restart: in the middle of a wait, deterministically)."""

    def __init__(self, *, at_s: float) -> None:
        super().__init__()
        self.at_s = at_s
        self.on_time = None

    def sleep_s(self, seconds: float) -> None:
        """Advance the clock; the first sleep that reaches `at_s` runs the action."""
        super().sleep_s(seconds)
        if self.on_time is not None and self.now_s() >= self.at_s:
            action, self.on_time = self.on_time, None
            action()


def make_emulator(*, driver: str, clock: SimClock, **kwargs):
    """Return a stage emulator of a driver with its default settings."""
    return {"asi": AsiEmulator, "prior": PriorEmulator, "zaber": ZaberEmulator}[driver](clock=clock, **kwargs)


def driver_config(*, driver: str, url: str, **extra) -> dict:
    """Return the config dict a driver is built from (axis signs x +1, y -1)."""
    axes = {a: {"sign": s} for a, s in SIGNS.items()}
    if driver == "zaber":
        axes = {a: {**t, "um_per_microstep": "0.047625"} for a, t in axes.items()}
    return {"driver": driver, "port": url, "baud": 9600, "axes": axes, "reply_timeout_s": 0.15, **extra}


def build_case(*, kind: str, request, emulator_kwargs: dict | None = None,
               clock: SimClock | None = None) -> StageCase:
    """Return the case of a kind: virtual, or <driver>-emu / <driver>-pty."""
    clock = clock or SimClock()
    if kind == "virtual":
        return StageCase(kind=kind, stage=VirtualStage(truth=StageTruth(), limits=LIMITS, clock=clock),
                         clock=clock)
    driver, over = kind.split("-")
    emulator = make_emulator(driver=driver, clock=clock, **(emulator_kwargs or {}))
    served = serve_emulator(emulator=emulator, over=over, name=f"stage-{next(_names)}")
    request.addfinalizer(served.stop)
    stage = build_stage(config=driver_config(driver=driver, url=served.url), name=kind, limits=LIMITS, clock=clock)
    request.addfinalizer(stage.transport.close)
    return StageCase(kind=kind, stage=stage, clock=clock, emulator=emulator, resolution_um=RESOLUTION_UM[driver])


DRIVER_KINDS = [f"{d}-{o}" for d in DRIVERS for o in ("emu", "pty")]


@pytest.fixture(params=["virtual", *DRIVER_KINDS])
def case(request) -> StageCase:
    """Every stage: the VirtualStage and each driver on emu:// and on a pty."""
    return build_case(kind=request.param, request=request)


@pytest.fixture(params=DRIVER_KINDS)
def driver_case(request) -> StageCase:
    """Each driver on emu:// and on a pty."""
    return build_case(kind=request.param, request=request)


@pytest.fixture(params=[f"{d}-emu" for d in DRIVERS])
def emu_case(request) -> StageCase:
    """Each driver in process (fault tests that count bytes exactly)."""
    return build_case(kind=request.param, request=request)
