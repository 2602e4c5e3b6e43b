"""Contract-suite sensor cases: both drivers on their emulators (emu://, pty) behind the gauge rig, and its sensor."""

import itertools
from collections.abc import Callable
from dataclasses import dataclass

from rigcal.devices.drivers.keyence import KeyenceSensor
from rigcal.devices.drivers.microepsilon import MicroEpsilonSensor
from rigcal.devices.interfaces import DisplacementSensor
from rigcal.devices.simulated.emulators.base import Fault
from rigcal.devices.simulated.emulators.keyence import KeyenceEmulator
from rigcal.devices.simulated.emulators.microepsilon import MicroEpsilonEmulator
from rigcal.devices.simulated.emulators.pty_host import PtyHost
from rigcal.devices.simulated.emulators.registry import register_emulator, unregister_emulator
from rigcal.devices.simulated.emulators.sensor_signal import SensorSignal, follow_sensor
from rigcal.devices.simulated.gauge import GaugeTruth, VirtualGaugeRig

NOISE_UM = 2.0
ILD_MID_UM = 5000.0  # the gauge reads 0 at the stand-off; the ILD1420-10 reads 0…10 mm, so mid-range there
_names = itertools.count()


@dataclass
class SensorCase:
    """A sensor under test, what it should read, and how to break it (None where nothing can break)."""

    sensor: DisplacementSensor
    rig: VirtualGaugeRig
    offset_um: float
    quantum_um: float
    emulator: object | None = None
    break_line: Callable[[], None] | None = None

    def expected_um(self) -> float:
        """Return the noise-free reading sensor A should give now."""
        return self.rig.read_true_um()[0] + self.offset_um


def build_gauge() -> VirtualGaugeRig:
    """A gauge rig with 2 µm sensor noise."""
    return VirtualGaugeRig(truth=GaugeTruth(noise_sigma_um=NOISE_UM), seed=5)


def serve(*, emulator, over: str, request) -> str:
    """Return a port for an emulator, in process (emu://) or on a pseudo-terminal, torn down after the test."""
    if over == "emu":
        name = f"sensor-{next(_names)}"
        request.addfinalizer(lambda: unregister_emulator(name=name))
        return register_emulator(name=name, emulator=emulator)
    host = PtyHost(emulator=emulator).start()
    request.addfinalizer(host.stop)
    return host.path


def build_case(*, kind: str, request) -> SensorCase:
    """Return the case of a kind: virtual, keyence-emu, keyence-pty, ild-emu, ild-pty."""
    rig = build_gauge()
    if kind == "virtual":
        return SensorCase(sensor=rig.sensors["A"], rig=rig, offset_um=0.0, quantum_um=0.0)
    driver, over = kind.split("-")
    if driver == "keyence":
        emulator = KeyenceEmulator(signals=[SensorSignal(source=follow_sensor(sensor=rig.sensors["A"]))])
        sensor = KeyenceSensor(name="A", port=serve(emulator=emulator, over=over, request=request),
                               timeout_s=0.2)
        case = SensorCase(sensor=sensor, rig=rig, offset_um=0.0, quantum_um=1.0, emulator=emulator)
        case.break_line = lambda: emulator.inject(Fault("no_reply", count=10**6))
    else:
        source = follow_sensor(sensor=rig.sensors["A"], offset_um=ILD_MID_UM)
        emulator = MicroEpsilonEmulator(signal=SensorSignal(source=source))
        sensor = MicroEpsilonSensor(name="A", port=serve(emulator=emulator, over=over, request=request),
                                    timeout_s=0.2)
        case = SensorCase(sensor=sensor, rig=rig, offset_um=ILD_MID_UM, quantum_um=0.16, emulator=emulator)
        case.break_line = lambda: emulator.inject_stream(kind="silent", count=10**9)
    request.addfinalizer(sensor.close)
    return case
