"""Soft travel limits: the box in µm a stage is never commanded out of (checked before any byte is sent)."""

from dataclasses import dataclass

import numpy as np

from rigcal.devices.errors import LimitError


@dataclass(frozen=True)
class AxisLimits:
    """Soft travel limits of one axis, in µm of the stage frame."""

    min_um: float
    max_um: float

    def contains(self, value_um: float) -> bool:
        """Return whether a position lies inside the limits (inclusive)."""
        return self.min_um <= value_um <= self.max_um


@dataclass(frozen=True)
class StageLimits:
    """Soft travel limits of a stage; z is None on an XY stage."""

    x: AxisLimits
    y: AxisLimits
    z: AxisLimits | None = None

    def check(self, *, x_um: float, y_um: float, z_um: float | None = None, what: str = "target") -> None:
        """Raise LimitError naming the first axis of a position outside the limits."""
        for name, value, lim in (("x_um", x_um, self.x), ("y_um", y_um, self.y), ("z_um", z_um, self.z)):
            if value is None or lim is None:
                continue
            if not np.isfinite(value):
                raise LimitError(f"{what} {name}={value} is not a finite number", field=name)
            if not lim.contains(value):
                raise LimitError(
                    f"{what} {name}={value:.3f} is outside the soft travel limits "
                    f"[{lim.min_um:.1f}, {lim.max_um:.1f}] µm", field=name)

    def to_dict(self) -> dict:
        """Return the limits as plain data."""
        out: dict[str, dict | None] = {"x": vars(self.x), "y": vars(self.y)}
        out["z"] = vars(self.z) if self.z is not None else None
        return out
