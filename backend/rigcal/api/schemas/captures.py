"""Schemas of the captures resource (…Read out); uploads arrive as multipart form fields."""

from datetime import datetime
from typing import Any

from pydantic import BaseModel
from pydantic.dataclasses import dataclass as pydantic_dataclass

from rigcal.api.schemas.jobs import JobOutcomeRead
from rigcal.formats.bundles import FrameEntry


class CaptureCreatedRead(BaseModel):
    id: int
    frames: int


class CaptureListItemRead(JobOutcomeRead):
    id: int
    kind: str
    source: str
    status: str
    rig_id: str | None
    frames: int
    created_at: datetime
    job_id: str | None = None


@pydantic_dataclass(frozen=True)
class CaptureFrameRead(FrameEntry):
    """A stored frame: as its bundle listed it (the formats' one type of it), and the hash of its stored image."""

    sha256: str


class CaptureRead(BaseModel):
    id: int
    kind: str
    source: str
    status: str
    rig_id: str | None
    job_id: str | None
    created_at: datetime
    meta: dict[str, Any]
    frames: list[CaptureFrameRead]
