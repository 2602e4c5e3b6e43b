"""Rigs: a named group of devices, and the registry the app holds them in."""

from dataclasses import dataclass, field
from typing import Any

from rigcal.devices.interfaces import Camera, DisplacementSensor, Stage
from rigcal.errors import NotFoundError


@dataclass
class Rig:
    """One rig: a stage, a camera, optional sensors; `truth` is set on virtual rigs only."""

    id: str
    name: str
    kind: str
    stage: Stage
    camera: Camera | None = None
    sensors: dict[str, DisplacementSensor] = field(default_factory=dict)
    truth: Any = None
    clock: Any = None
    objective: str | None = None
    binning: int = 1
    nominal_um_per_px: float | None = None

    def devices(self) -> list:
        """Return every device of the rig."""
        return [d for d in (self.stage, self.camera, *self.sensors.values()) if d is not None]

    def faults(self) -> list[dict]:
        """Return the faults of the rig's devices."""
        return [{"device": d.name, "kind": d.kind, "message": d.fault} for d in self.devices() if d.fault]


class RigRegistry:
    """The configured rigs, by id, in configuration order."""

    def __init__(self, rigs: list[Rig]) -> None:
        self._rigs = {rig.id: rig for rig in rigs}

    def get(self, rig_id: str) -> Rig:
        """Return a rig or raise NotFoundError."""
        try:
            return self._rigs[rig_id]
        except KeyError:
            raise NotFoundError(f"no rig {rig_id!r}; configured: {', '.join(self._rigs)}", field="rig_id") from None

    def all(self) -> list[Rig]:
        """Return every rig."""
        return list(self._rigs.values())
