"""What the three stage emulators share: a motion model over a VirtualStage, travel ranges, move faults."""

from rigcal.devices.interfaces import AxisLimits, StageLimits
from rigcal.devices.simulated.emulators.base import LineEmulator
from rigcal.devices.simulated.emulators.motion import MotionModel
from rigcal.devices.simulated.stage import VirtualStage
from rigcal.devices.simulated.truth import StageTruth

# The emulated controller enforces its own travel range; the physics stage must never refuse a move.
_UNBOUNDED = AxisLimits(-1e12, 1e12)


def build_physics_stage(*, clock, has_z: bool = False, truth: StageTruth | None = None,
                        seed: int = 0) -> VirtualStage:
    """Return a VirtualStage for an emulator to drive (ideal physics unless a truth is given)."""
    limits = StageLimits(x=_UNBOUNDED, y=_UNBOUNDED, z=_UNBOUNDED if has_z else None)
    return VirtualStage(truth=truth or StageTruth(), limits=limits, clock=clock, seed=seed,
                        name="emulated-physics")


class StageEmulator(LineEmulator):
    """A stage controller: axes in native units with a travel range, moving on a MotionModel."""

    def __init__(self, *, clock, um_per_native: dict[str, float], speed_per_s: dict[str, float],
                 range_native: dict[str, tuple[float, float]], stage: VirtualStage | None = None,
                 busy_delay_s: float = 0.0) -> None:
        super().__init__(clock=clock)
        # A controller whose busy flag rises only this long after a move starts (the motion starts at once).
        self.busy_delay_s = busy_delay_s
        self.stage = stage or build_physics_stage(clock=clock, has_z="z" in um_per_native)
        self.motion = MotionModel(clock=clock, um_per_native=um_per_native, speed_per_s=speed_per_s,
                                  stage=self.stage)
        self.range_native = dict(range_native)

    def is_in_range(self, axis: str, value: float) -> bool:
        """Return whether a native target lies inside the controller's travel range."""
        lo, hi = self.range_native[axis]
        return lo <= value <= hi

    def reported_moving_axes(self) -> list[str]:
        """Return the axes the busy flag shows moving: none until `busy_delay_s` after the last move began."""
        if self.clock.now_s() < self.motion.last_start_s + self.busy_delay_s:
            return []
        return self.motion.find_moving_axes()

    def power_cycle(self) -> None:
        """Restart the controller: motion stops, counters read 0 where the stage stands, settings revert."""
        with self._lock:
            self.motion.reset_counters()
            self._pending_in.clear()
            self._out.clear()
            self.on_power_up()

    def on_power_up(self) -> None:
        """Revert the settings a restart loses (nothing by default)."""

    def move_end_s(self) -> float:
        """Return when the motion in progress ends."""
        return self.motion.end_s()

    def read_native_position(self, axis: str) -> float:
        """Return an axis's position now, in native units (for tests)."""
        with self._lock:
            return self.motion.position(axis)
