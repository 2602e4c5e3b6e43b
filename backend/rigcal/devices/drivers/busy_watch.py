"""When "not busy" may be believed after a move is sent (docs/devices.md, "A busy flag that rises late").

A controller acknowledges a move at once but may raise its busy flag only some time later (while it
plans the move, or after the first poll of a slow line). A "not busy" read in that gap would end the
wait before the stage has left, and the move would be reported at a position it is about to leave.
So after a move is sent, "not busy" counts only once one of these holds:

- busy has been seen since the move was sent (the flag works; its fall is the end of the move);
- a halt was sent since (the move is over, wherever it stopped);
- the stage reads at the target (within the stage's reach tolerance);
- the rise window has passed since the move was sent and the reading has not changed for
  `SETTLE_S` (the controller did not start, or stopped short: the outcome says so).

The caller's wait timeout bounds all of it.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

from rigcal.devices.stage_state import Position, reached_target

# How long a reading must stay unchanged, after the rise window, to count as "standing still" (s).
SETTLE_S = 0.1


@dataclass
class MoveWatch:
    """One sent move whose end is not yet confirmed: its target (None for homing), when, and the halts then."""

    target: Position | None
    sent_s: float
    halts: int
    busy_seen: bool = False
    last_position: Position | None = None
    last_change_s: float = field(default=0.0)

    def __post_init__(self) -> None:
        self.last_change_s = self.sent_s

    def still_means_done(self, *, read_position: Callable[[], Position], now_s: float, halts: int,
                         window_s: float, tolerance_um: float) -> bool:
        """Return whether a "not busy" read now means the move is over (reads the position if unsure)."""
        if self.busy_seen or halts != self.halts:
            return True
        here = read_position()
        if self.target is not None and reached_target(target=self.target, position=here, tolerance_um=tolerance_um):
            return True
        if here != self.last_position:
            self.last_position, self.last_change_s = here, now_s
            return False
        return now_s - self.sent_s >= window_s and now_s - self.last_change_s >= SETTLE_S
