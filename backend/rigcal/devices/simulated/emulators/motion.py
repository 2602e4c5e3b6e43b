"""Motion shared by the stage emulators: each axis runs linearly toward its target on an injectable clock.

Positions are in the controller's native units. Whenever the whole stage comes to rest (travel ended or
halted), the travel since it last rested is applied to the wrapped VirtualStage in µm as one move, so that
a virtual camera looking at that stage sees what the emulated controller did, with the virtual rig's
physics (scale errors, backlash, one repeatability draw per move) as for a direct move.
"""

from dataclasses import dataclass

from rigcal.devices.simulated.stage import VirtualStage


@dataclass
class _Segment:
    """One axis's travel: from start to target at speed (native units per s), begun at t0_s."""

    start: float
    target: float
    t0_s: float
    speed_per_s: float

    @property
    def end_s(self) -> float:
        """Return when the travel ends."""
        return self.t0_s + abs(self.target - self.start) / self.speed_per_s

    def at(self, now_s: float) -> float:
        """Return the position at a time (linear, clamped at the target)."""
        if now_s >= self.end_s:
            return self.target
        step = self.speed_per_s * max(0.0, now_s - self.t0_s)
        return self.start + step if self.target >= self.start else self.start - step


class MotionModel:
    """Per-axis linear motion in native units; finished travel is applied to a VirtualStage in µm."""

    def __init__(self, *, clock, um_per_native: dict[str, float], speed_per_s: dict[str, float],
                 stage: VirtualStage | None = None, start: dict[str, float] | None = None) -> None:
        self.clock = clock
        self.stage = stage
        self.um_per_native = dict(um_per_native)
        self.speed_per_s = dict(speed_per_s)
        begin = start or {}
        self._segments = {axis: _Segment(begin.get(axis, 0.0), begin.get(axis, 0.0), clock.now_s(), 1.0)
                          for axis in um_per_native}
        self._applied = {axis: seg.target for axis, seg in self._segments.items()}
        self.last_start_s = clock.now_s()

    @property
    def axes(self) -> tuple[str, ...]:
        """Return the axis names."""
        return tuple(self._segments)

    def position(self, axis: str) -> float:
        """Return an axis's position now, in native units."""
        self.update()
        return self._segments[axis].at(self.clock.now_s())

    def target(self, axis: str) -> float:
        """Return an axis's current target, in native units."""
        return self._segments[axis].target

    def find_moving_axes(self) -> list[str]:
        """Return the axes still travelling."""
        now_s = self.clock.now_s()
        self.update()
        return [axis for axis, seg in self._segments.items() if now_s < seg.end_s]

    def end_s(self) -> float:
        """Return when the last axis ends its travel."""
        return max(seg.end_s for seg in self._segments.values())

    def start(self, targets: dict[str, float], *, t0_s: float | None = None) -> None:
        """Send axes toward targets from where they are at t0_s (now by default)."""
        t0_s = self.clock.now_s() if t0_s is None else t0_s
        self.last_start_s = t0_s
        for axis, target in targets.items():
            here = self._segments[axis].at(t0_s)
            self._segments[axis] = _Segment(here, float(target), t0_s, self.speed_per_s[axis])
        self.update()

    def halt(self, *, axes: list[str] | None = None) -> list[str]:
        """Stop the axes (all by default) where they are now; return those that were moving."""
        now_s = self.clock.now_s()
        chosen = self._segments if axes is None else axes
        stopped = [axis for axis in chosen if now_s < self._segments[axis].end_s]
        for axis in stopped:
            here = self._segments[axis].at(now_s)
            self._segments[axis] = _Segment(here, here, now_s, self.speed_per_s[axis])
        self.update()
        return stopped

    def reset_counters(self) -> None:
        """Stop where the stage is and count from 0 there (a controller restart: the stage itself stays put)."""
        self.halt()
        now_s = self.clock.now_s()
        for axis in self._segments:
            self._segments[axis] = _Segment(0.0, 0.0, now_s, self.speed_per_s[axis])
            self._applied[axis] = 0.0

    def update(self) -> None:
        """Once every axis is at rest, apply the travel not yet applied to the VirtualStage, as one move."""
        now_s = self.clock.now_s()
        if any(now_s < seg.end_s for seg in self._segments.values()):
            return
        delta_um = {}
        for axis, seg in self._segments.items():
            if seg.target != self._applied[axis]:
                delta_um[axis] = (seg.target - self._applied[axis]) * self.um_per_native[axis]
                self._applied[axis] = seg.target
        if delta_um and self.stage is not None:
            self._apply_um(delta_um)

    def _apply_um(self, delta_um: dict[str, float]) -> None:
        assert self.stage is not None  # called only where there is a stage
        dz_um = delta_um.get("z", 0.0) if self.stage.has_z else 0.0
        # The emulated controller owns the travel range; the virtual stage only supplies the physics.
        self.stage.move_rel(dx_um=delta_um.get("x", 0.0), dy_um=delta_um.get("y", 0.0), dz_um=dz_um, wait=False)
