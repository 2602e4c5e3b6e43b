"""The device tables of the rig file — `[rig.stage]`, `[rig.camera]`, `[[rig.sensors]]` — as pydantic models.

Each model's `to_config` returns the config dict the driver's own factory takes (`build_stage`, `build_camera`,
`KeyenceSensor.from_config`, `MicroEpsilonSensor.from_config`): the keys given, the drivers default the rest.
"""

import functools
import operator
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, Field, model_validator

from rigcal.devices.drivers.keyence import get_head_format
from rigcal.devices.rigfile.fields import MAX_INT, Int, Limits, PositiveInt, PositiveNumber, Table, between, refuse
from rigcal.errors import ValidationError


def _unit(value: Any) -> str:
    """Return an exact unit (µm per native step) as a decimal string, so the driver's Fraction is exact."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        refuse(f"must be a positive number (a string keeps it exact), not {value!r}")
    try:
        ok = float(value) > 0
    except ValueError:
        ok = False
    return str(value) if ok else refuse(f"must be a positive number of µm, not {value!r}")


def _index_or_text(what: str):
    def check(value: Any) -> int | str:
        if isinstance(value, bool) or not isinstance(value, int | str):
            refuse(f"must be {what}, not {value!r}")
        return value
    return BeforeValidator(check)


def _head(value: str) -> str:
    try:
        get_head_format(head=value)
    except ValidationError as exc:
        refuse(exc.message)
    return value


Unit = Annotated[Any, BeforeValidator(_unit)]
Sign = Annotated[int, AfterValidator(lambda v: v if v in (1, -1) else refuse(f"must be 1 or -1, not {v!r}"))]


class AsiAxis(Table):
    sign: Sign = 1


class PriorAxis(AsiAxis):
    um_per_step: Unit | None = None


MicrostepResolution = Annotated[Int, between(1, 65_536, "must be a microstep resolution in 1…65536")]


class ZaberAxis(AsiAxis):
    um_per_microstep: Unit | None = None
    microstep_resolution: MicrostepResolution | None = None
    address: Annotated[Int, between(1, MAX_INT, "must be a valid Zaber address number")] | None = None
    axis: Annotated[Int, between(0, MAX_INT, "must be a valid Zaber axis number")] | None = None


class AsiAxes(Table):
    """`axes = {x = {...}, y = {...}, z = {...}?}`: x and y are required once axes is given."""

    x: AsiAxis
    y: AsiAxis
    z: AsiAxis | None = None


class PriorAxes(AsiAxes):
    x: PriorAxis
    y: PriorAxis
    z: PriorAxis | None = None

    @model_validator(mode="after")
    def _xy_from_controller(self) -> "PriorAxes":
        for name in ("x", "y"):
            if getattr(self, name).um_per_step is not None:
                refuse("is read from the Prior controller (RES,s); only axes.z needs it", key=f"{name}.um_per_step")
        return self


class ZaberAxes(AsiAxes):
    x: ZaberAxis
    y: ZaberAxis
    z: ZaberAxis | None = None


class StageTable(Table):
    """The keys of every stage driver; `axes` absent means x and y with sign 1."""

    driver: str
    name: str | None = None
    port: str
    baud: PositiveInt | None = None
    reply_timeout_s: PositiveNumber | None = None
    query_retries: Annotated[Int, between(0, 10, "must lie in 0…10")] | None = None
    busy_rise_window_s: Annotated[PositiveNumber, AfterValidator(
        lambda v: v if v <= 10 else refuse(f"must be at most 10 s, not {v!r}"))] | None = None
    limits: Limits
    axes: AsiAxes | None = None

    @model_validator(mode="after")
    def _z_limits(self) -> "StageTable":
        if self.axes is not None and self.axes.z is not None and self.limits.z is None:
            refuse("must have z when axes.z is configured", key="limits")
        return self

    def to_config(self) -> dict:
        """Return the stage config dict that `build_stage` takes (the limits are the spec's own)."""
        return {"name": self.driver, "axes": {"x": {}, "y": {}}} | self.model_dump(exclude_none=True,
                                                                                  exclude={"limits"})


class AsiStageTable(StageTable):
    driver: Literal["asi"]


class PriorStageTable(StageTable):
    driver: Literal["prior"]
    axes: PriorAxes | None = None
    max_speed_um_s: PositiveNumber | None = None


class ZaberStageTable(StageTable):
    driver: Literal["zaber"]
    axes: ZaberAxes | None = None
    um_per_microstep: Unit | None = None
    microstep_resolution: MicrostepResolution | None = None


class CameraTable(Table):
    driver: str
    name: str | None = None

    def to_config(self, *, base_dir: Path) -> dict:
        """Return the camera config dict that `build_camera` takes."""
        return {"name": self.driver} | self.model_dump(exclude_none=True)


class VirtualCameraTable(CameraTable):
    driver: Literal["virtual"]


class VideoCameraTable(CameraTable):
    driver: Literal["opencv", "uvc"]
    source: Annotated[Any, _index_or_text("a camera index or a file/URL string")] = 0


class FolderCameraTable(CameraTable):
    driver: Literal["folder"]
    path: str
    pattern: str = "*"
    wrap: bool = False

    def to_config(self, *, base_dir: Path) -> dict:
        # A relative path is relative to the rig file's folder.
        return super().to_config(base_dir=base_dir) | {"path": str(base_dir / self.path)}


class BaslerCameraTable(CameraTable):
    driver: Literal["basler"]
    serial: Annotated[Any, _index_or_text("the camera's serial number"), AfterValidator(str)] = None
    timeout_s: PositiveNumber = 1.0


class SensorTable(Table):
    driver: str
    name: str
    port: str
    baud: PositiveInt | None = None
    timeout_s: PositiveNumber | None = None

    def to_config(self) -> dict:
        """Return the sensor config dict that the driver's `from_config` takes."""
        return self.model_dump(exclude_none=True)


class KeyenceTable(SensorTable):
    driver: Literal["keyence"]
    amplifier: Annotated[Int, between(0, 99, "must lie in 0…99")] = 0
    head: Annotated[str, AfterValidator(_head)] = "IL-065"
    command: Literal["SR", "M0"] = "SR"


class MicroEpsilonTable(SensorTable):
    driver: Literal["microepsilon"]


def _by_driver(*tables: type[Table]) -> Any:
    return Annotated[functools.reduce(operator.or_, tables), Field(discriminator="driver")]


StageTables = _by_driver(AsiStageTable, PriorStageTable, ZaberStageTable)
CameraTables = _by_driver(VideoCameraTable, FolderCameraTable, BaslerCameraTable, VirtualCameraTable)
SensorTables = _by_driver(KeyenceTable, MicroEpsilonTable)
