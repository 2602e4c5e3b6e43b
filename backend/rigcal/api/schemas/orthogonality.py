"""Schemas of sweeps and orthogonality (…Create in, …Read out); sweep uploads arrive as a multipart field."""

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.dataclasses import dataclass as pydantic_dataclass

from rigcal.api.schemas.base import Id, InputModel, PositionUm, Seed
from rigcal.api.schemas.jobs import JobOutcomeRead
from rigcal.formats.sweep_csv import SweepReading

# JSON has no tuples: the tuples take lists (strict=False) while their numbers stay strict.
Finite = Annotated[float, Field(allow_inf_nan=False, strict=True)]
Triple = Annotated[tuple[Finite, Finite, Finite], Field(strict=False)]
Angle = Annotated[float, Field(ge=0.0, le=180.0, allow_inf_nan=False, strict=True)]
DirectionAngles = Annotated[tuple[Angle, Angle, Angle],
                            Field(strict=False, description="direction angles (α, β, γ) against U, V, W, in degrees")]


class SweepCreatedRead(BaseModel):
    id: int
    points: int


class _SweepBase(BaseModel):
    id: int
    source: str
    status: str
    rig_id: str | None
    job_id: str | None
    created_at: datetime


class SweepListItemRead(_SweepBase, JobOutcomeRead):
    points: int


@pydantic_dataclass(frozen=True)
class SweepPointRead(SweepReading):
    """A stored sweep point: the reading (the formats' one type of it) and its place in the sweep."""

    index: int


class SweepRead(_SweepBase):
    meta: dict[str, Any]
    points_per_axis: dict[str, int]
    points: list[SweepPointRead]


class RigSweepCreate(InputModel):

    points_per_axis: int = Field(default=25, ge=3, le=1000)
    span_um: float = Field(default=10000.0, gt=0, allow_inf_nan=False,
                           description="travel per axis, centred on the current position")
    dwell_s: float = Field(default=0.2, ge=0, le=60, allow_inf_nan=False,
                           description="wait at standstill before each reading")


class OrthogonalityCreate(InputModel):
    sweep_id: Id
    threshold_deg: float = Field(default=0.1, gt=0, lt=90, allow_inf_nan=False,
                                 description="T_abc of Table 1: |angle − 90°| within it counts as orthogonal")
    method: Literal["robust", "paper"] = Field(
        default="robust", description="robust: MSAC line fit; paper: the 0.02 mm gross-error filter")
    gross_threshold_um: float = Field(default=20.0, gt=0, allow_inf_nan=False,
                                      description="the paper filter's distance threshold")
    bootstrap: int = Field(default=0, ge=0, le=2000, description="bootstrap resamples checking the uncertainty")
    seed: Seed = Field(default=0, description="seed of the bootstrap")


class PairsRead(BaseModel):
    xy: float | None
    xz: float | None
    yz: float | None


class IntervalsRead(BaseModel):
    xy: list[float | None]
    xz: list[float | None]
    yz: list[float | None]


class OrthogonalityRead(BaseModel):
    """A stored result: the contract keys typed, everything else of the analysis passed through."""

    model_config = ConfigDict(extra="allow")

    id: int
    sweep_id: int
    job_id: str | None
    method: str
    threshold_deg: float
    angles_deg: PairsRead
    uncertainty_deg: PairsRead
    ci95_deg: IntervalsRead
    orthogonal: bool
    verdict: dict[str, Any]
    squareness: dict[str, Any]
    straightness_um: dict[str, Any]
    points: list[dict[str, Any]]
    params: dict[str, Any]
    software_version: str
    created_at: datetime


class TransformCreate(InputModel):
    x_um: PositionUm
    y_um: PositionUm
    z_um: PositionUm
    method: Literal["paper", "exact"] = Field(
        default="exact", description="paper: Method() of eq. 4–12; exact: the inverse of the axis matrix")
    inverse: bool = Field(default=False, description="false: orthogonal frame → stage; true: stage → orthogonal")


class PointRead(BaseModel):
    x_um: float
    y_um: float
    z_um: float


class TransformRead(PointRead):
    id: int
    method: str
    inverse: bool
    from_frame: str
    to_frame: str
    input: PointRead
    paper: PointRead
    exact: PointRead
    paper_minus_exact_um: float


class SensorAnglesCreate(InputModel):

    a: DirectionAngles = (0.0, 90.0, 90.0)
    b: DirectionAngles = (90.0, 0.0, 90.0)
    c: DirectionAngles = (90.0, 90.0, 0.0)


class TrajectoryAnglesCreate(InputModel):

    u: DirectionAngles = (0.0, 90.0, 90.0)
    v: DirectionAngles = (90.0, 0.0, 90.0)
    w: DirectionAngles = (90.0, 90.0, 0.0)


class SimulateCreate(InputModel):

    gauge_block_mm: Triple = Field(default=(12.0, 12.0, 12.0), description="L, W, H of the gauge block")
    standoff_mm: float = Field(default=50.0, gt=0, allow_inf_nan=False)
    block_rotation_deg: Triple = Field(default=(0.0, 0.0, 0.0), description="Θ = (θu, θv, θw)")
    sensor_direction_angles_deg: SensorAnglesCreate = SensorAnglesCreate()
    trajectory_direction_angles_deg: TrajectoryAnglesCreate = TrajectoryAnglesCreate()
    points_per_axis: int = Field(default=25, ge=3, le=1000)
    rotation_order: Literal["wvu", "uvw"] = Field(
        default="wvu", description="wvu: about U, then V, then W (reproduces Tables 2–3); uvw: eq. 14 as printed")
    reading: Literal["beam", "coordinate"] = Field(
        default="beam", description="beam: the distance along the beam, as a sensor reports it; coordinate: the "
                                    "surface point's U, V or W coordinate, as step 4 words it")


class SimulateRead(BaseModel):
    model_config = ConfigDict(extra="allow")

    true_angles_deg: PairsRead
    measured_angles_deg: PairsRead
    delta_deg: PairsRead
    fitted_direction_angles_deg: dict[str, list[float | None]]
