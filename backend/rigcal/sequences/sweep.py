"""Laser sweep plans (paper 001 §5): X, then Y, then Z across a span centred on a start position, and the
step that moves a three-axis stage to one plan point and reads sensors A, B, C there at standstill."""

from dataclasses import dataclass

import numpy as np

from rigcal.devices.errors import DeviceStateError, LimitError
from rigcal.devices.interfaces import DisplacementSensor, Stage, StageLimits
from rigcal.errors import ValidationError
from rigcal.formats.sweep_csv import AXES, SweepReading

SENSORS = ("A", "B", "C")  # facing the gauge block's X, Y, Z test surfaces: readings u, v, w
MIN_POINTS_PER_AXIS = 3
MAX_POINTS_PER_AXIS = 1000


@dataclass(frozen=True)
class SweepTarget:
    """One commanded plan point: the axis that moves and the absolute target (µm, stage frame)."""

    axis: str
    x_um: float
    y_um: float
    z_um: float


@dataclass(frozen=True)
class SweepPlan:
    """Points along X, then Y, then Z, centred on `center_um`; a dwell before each reading; back at the end."""

    center_um: tuple[float, float, float]
    points_per_axis: int
    span_um: float
    dwell_s: float
    targets: tuple[SweepTarget, ...]

    def to_dict(self) -> dict:
        """Return the plan as plain data (it is stored with its job)."""
        return {"name": "sweep", "center_um": list(self.center_um), "points_per_axis": self.points_per_axis,
                "span_um": self.span_um, "dwell_s": self.dwell_s, "targets": [vars(t) for t in self.targets]}


def make_sweep_plan(*, center_um: tuple[float, float, float], points_per_axis: int = 25,
                    span_um: float = 10000.0, dwell_s: float = 0.2) -> SweepPlan:
    """Plan `points_per_axis` evenly spaced points over [-span/2, +span/2] per axis, X then Y then Z."""
    if not MIN_POINTS_PER_AXIS <= points_per_axis <= MAX_POINTS_PER_AXIS:
        raise ValidationError(f"points_per_axis must lie in [{MIN_POINTS_PER_AXIS}, {MAX_POINTS_PER_AXIS}], "
                              f"got {points_per_axis}", field="points_per_axis")
    if not (np.isfinite(span_um) and span_um > 0):
        raise ValidationError(f"span_um must be positive, got {span_um}", field="span_um")
    if not (np.isfinite(dwell_s) and dwell_s >= 0):
        raise ValidationError(f"dwell_s must not be negative, got {dwell_s}", field="dwell_s")
    cx, cy, cz = (float(c) for c in center_um)
    center = (cx, cy, cz)
    offsets_um = np.linspace(-span_um / 2.0, span_um / 2.0, points_per_axis)
    targets = []
    for k, axis in enumerate(AXES):
        for offset_um in offsets_um:
            target = list(center)
            target[k] += float(offset_um)
            targets.append(SweepTarget(axis, *target))
    return SweepPlan(center, points_per_axis, float(span_um), float(dwell_s), tuple(targets))


def check_sweep_limits(*, plan: SweepPlan, limits: StageLimits) -> None:
    """Raise LimitError naming the first plan point outside the soft travel limits (before anything moves)."""
    for index, t in enumerate(plan.targets):
        try:
            limits.check(x_um=t.x_um, y_um=t.y_um, z_um=t.z_um, what=f"sweep point {index} ({t.axis})")
        except LimitError as exc:
            raise LimitError(exc.message, field=f"points[{index}].{exc.field}") from None


def check_sweep_devices(*, rig_id: str, stage: Stage, sensors: dict) -> None:
    """Refuse a rig that cannot sweep: no Z axis, or not all of sensors A, B, C."""
    missing = [name for name in SENSORS if name not in sensors]
    if missing:
        raise DeviceStateError(f"rig {rig_id!r} has no sensor(s) {', '.join(missing)}; a sweep needs A, B and C",
                               field="rig_id")
    if not stage.has_z:
        raise DeviceStateError(f"rig {rig_id!r} has no Z axis; a sweep needs a three-axis stage", field="rig_id")


def run_sweep_point(*, plan: SweepPlan, index: int, stage: Stage, sensors: dict[str, DisplacementSensor],
                    clock) -> SweepReading:
    """Move to plan point `index`, wait for standstill, dwell, then read the encoders and sensors A, B, C."""
    t = plan.targets[index]
    stage.move_abs(x_um=t.x_um, y_um=t.y_um, z_um=t.z_um, wait=True)
    stage.wait()
    clock.sleep_s(plan.dwell_s)
    here = stage.position()
    assert here.z_um is not None  # a sweep runs on a three-axis stage (check_sweep_devices)
    u_um, v_um, w_um = (sensors[name].read_um() for name in SENSORS)
    return SweepReading(t.axis, here.x_um, here.y_um, here.z_um, u_um, v_um, w_um)


def return_to_center(*, plan: SweepPlan, stage: Stage) -> None:
    """Move back to the position the sweep started from."""
    x_um, y_um, z_um = plan.center_um
    stage.move_abs(x_um=x_um, y_um=y_um, z_um=z_um, wait=True)
