"""Serial stage drivers, one module per controller, and the factory that builds one from a config dict.

A config looks like `{"driver": "asi", "port": "emu://asi0", "baud": 9600,
"axes": {"x": {"sign": 1}, "y": {"sign": -1}}}`; see docs/devices.md for each driver's keys.
"""

from rigcal.devices.drivers.asi import build_asi_stage
from rigcal.devices.drivers.base import SerialStage
from rigcal.devices.drivers.prior import build_prior_stage
from rigcal.devices.drivers.zaber import build_zaber_stage
from rigcal.devices.interfaces import StageLimits
from rigcal.errors import ValidationError

BUILDERS = {"asi": build_asi_stage, "prior": build_prior_stage, "zaber": build_zaber_stage}


def build_stage(*, config: dict, name: str, limits: StageLimits, clock=None, connect: bool = True) -> SerialStage:
    """Build a serial stage driver from a config dict and (by default) connect it."""
    driver = config.get("driver")
    if driver not in BUILDERS:
        raise ValidationError(f"driver {driver!r} is not supported (supported: {', '.join(BUILDERS)})",
                              field="driver")
    stage = BUILDERS[driver](config=config, name=name, limits=limits, clock=clock)
    if connect:
        stage.connect()
    return stage
