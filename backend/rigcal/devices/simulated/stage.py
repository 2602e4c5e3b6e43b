"""The virtual XY(Z) stage: per-direction scale errors, backlash, squareness and repeatability noise.

Physics per axis (x, y): a commanded move Δ along an axis advances the carriage's nominal travel q by
Δ(1 + s±), where s± is the scale error of that direction. Backlash b makes the carriage lag half of b
behind in its direction of travel, so the true axis travel is a = q - d·b/2 with d the sign of the
last move on that axis (0 before any move). The lab position of the sample is a_x·ex + a_y·ey, with ex
= (1, 0) (the lab X is the true travel of +x) and ey = (-sin γ, cos γ) for the squareness error γ, plus
fresh Gaussian noise of σ per move (repeatability: it does not accumulate).
"""

import math

import numpy as np

from rigcal.devices.clock import SimClock
from rigcal.devices.interfaces import Position, Stage, StageLimits
from rigcal.devices.simulated.truth import StageTruth


class _AxisPhysics:
    """One axis: nominal carriage travel and the sign of its last move."""

    def __init__(self, *, scale_plus: float, scale_minus: float, backlash_um: float) -> None:
        self.scale_plus = scale_plus
        self.scale_minus = scale_minus
        self.backlash_um = backlash_um
        self.travel_um = 0.0
        self.last_dir = 0

    def apply_move(self, delta_um: float) -> None:
        """Advance the carriage by a commanded step."""
        if delta_um == 0:
            return
        direction = 1 if delta_um > 0 else -1
        scale = self.scale_plus if direction > 0 else self.scale_minus
        self.travel_um += delta_um * (1.0 + scale)
        self.last_dir = direction

    def true_um(self) -> float:
        """Return the true axis travel including the backlash lag."""
        return self.travel_um - self.last_dir * self.backlash_um / 2.0


class VirtualStage(Stage):
    """A simulated stage; `true_lab_um()` is the ground truth of where the sample is."""

    def __init__(self, *, truth: StageTruth, limits: StageLimits, clock: SimClock, seed: int = 0,
                 name: str = "virtual-stage", start_um: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        super().__init__(name=name, limits=limits)
        self.truth = truth
        self._clock = clock
        self._rng = np.random.default_rng(seed)
        self._cmd = list(start_um)
        self._x = _AxisPhysics(scale_plus=truth.scale_xp, scale_minus=truth.scale_xm,
                               backlash_um=truth.backlash_x_um)
        self._y = _AxisPhysics(scale_plus=truth.scale_yp, scale_minus=truth.scale_ym,
                               backlash_um=truth.backlash_y_um)
        self._origin_um = np.array(start_um[:2], dtype=float)
        self._noise_um = np.zeros(2)
        self._busy_until_s = 0.0
        self._halted = False

    def true_lab_um(self) -> np.ndarray:
        """Return the sample's true lab position (µm) relative to the lab origin."""
        gamma = math.radians(self.truth.squareness_deg)
        ax, ay = self._x.true_um(), self._y.true_um()
        lab = np.array([ax - ay * math.sin(gamma), ay * math.cos(gamma)])
        return self._origin_um + lab + self._noise_um

    def true_dirs(self) -> tuple[int, int]:
        """Return the sign of the last move on x and y (0 = none yet)."""
        return self._x.last_dir, self._y.last_dir

    def _do_position(self) -> Position:
        z = self._cmd[2] if self.has_z else None
        return Position(x_um=self._cmd[0], y_um=self._cmd[1], z_um=z)

    def _do_move_abs(self, x_um: float, y_um: float, z_um: float | None) -> None:
        dz = 0.0 if z_um is None else z_um - self._cmd[2]
        self._do_move_rel(x_um - self._cmd[0], y_um - self._cmd[1], dz)

    def _do_move_rel(self, dx_um: float, dy_um: float, dz_um: float) -> None:
        self._x.apply_move(dx_um)
        self._y.apply_move(dy_um)
        self._cmd = [self._cmd[0] + dx_um, self._cmd[1] + dy_um, self._cmd[2] + dz_um]
        if dx_um or dy_um:
            self._noise_um = self._rng.normal(0.0, self.truth.repeat_sigma_um, size=2)
        distance_um = max(abs(dx_um), abs(dy_um), abs(dz_um))
        self._busy_until_s = self._clock.now_s() + distance_um / self.truth.speed_um_s + self.truth.settle_s

    def _do_is_moving(self) -> bool:
        return self._clock.now_s() < self._busy_until_s

    def _do_wait(self, timeout_s: float) -> None:
        remaining_s = self._busy_until_s - self._clock.now_s()
        self._clock.sleep_s(min(max(remaining_s, 0.0), timeout_s))

    def _do_halt(self) -> None:
        # A simulated move completes instantly in physics; halting only ends the busy period.
        self._busy_until_s = self._clock.now_s()
