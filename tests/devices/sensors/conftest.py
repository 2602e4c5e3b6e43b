"""Sensor fixtures: the contract cases of cases.py, every kind and the ones on a serial line."""

import pytest

from tests.devices.sensors.cases import SensorCase, build_case


@pytest.fixture(params=["virtual", "keyence-emu", "keyence-pty", "ild-emu", "ild-pty"])
def sensor_case(request) -> SensorCase:
    """Every sensor kind."""
    return build_case(kind=request.param, request=request)


@pytest.fixture(params=["keyence-emu", "keyence-pty", "ild-emu", "ild-pty"])
def wired_case(request) -> SensorCase:
    """The sensors on a serial line, which can be broken."""
    return build_case(kind=request.param, request=request)
