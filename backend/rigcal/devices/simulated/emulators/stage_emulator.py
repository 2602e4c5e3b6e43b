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
                 range_native: dict[str, tuple[float, float]], stage: VirtualStage | None = None) -> None:
        super().__init__(clock=clock)
        self.stage = stage or build_physics_stage(clock=clock, has_z="z" in um_per_native)
        self.motion = MotionModel(clock=clock, um_per_native=um_per_native, speed_per_s=speed_per_s,
                                  stage=self.stage)
        self.range_native = dict(range_native)

    def is_in_range(self, axis: str, value: float) -> bool:
        """Return whether a native target lies inside the controller's travel range."""
        lo, hi = self.range_native[axis]
        return lo <= value <= hi

    def move_end_s(self) -> float:
        """Return when the motion in progress ends."""
        return self.motion.end_s()

    def read_native_position(self, axis: str) -> float:
        """Return an axis's position now, in native units (for tests)."""
        with self._lock:
            return self.motion.position(axis)
