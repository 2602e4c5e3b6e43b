"""The devices' exceptions: faults, states that forbid a request, travel limits, interrupted moves, rig files.
They carry what a client needs as data (the device, the rig, whether the stage may have moved, where a move
ended); `api/errors.py` maps them to HTTP."""

from rigcal.errors import ConflictError, RigCalError, ValidationError


class DeviceError(RigCalError):
    """A device failed or misbehaved; the rig is marked faulted."""

    def __init__(self, message: str, *, device: str | None = None, rig_id: str | None = None,
                 may_have_moved: bool | None = None, rejected: bool = False, **where) -> None:
        super().__init__(message, **where)
        self.device = device
        self.rig_id = rig_id
        # The controller answered with its own error reply (`:N-<n>`, `E,<n>`, `RJ`): the command was
        # refused, so a refused move never started; a refused query may be asked again.
        self.rejected = rejected
        # For a failed move: whether the command could have reached the controller (so the stage may
        # stand anywhere between where it was and the target). None when no move was involved.
        self.may_have_moved = may_have_moved


class DeviceStateError(ConflictError):
    """A device is in a state that forbids the request (faulted, halted, disconnected, missing)."""


class RigBusyError(ConflictError):
    """Another job or client holds the rig."""


class LimitError(ValidationError):
    """A move or plan would take the stage outside its soft travel limits."""


class MoveInterrupted(RigCalError):
    """A move ended away from its target (halted, or stopped short by the controller); `outcome` says where."""

    def __init__(self, message: str, *, outcome: dict, **where) -> None:
        super().__init__(message, **where)
        self.outcome = outcome


class RigFileError(ValidationError):
    """The rig file is unreadable or a value in it is wrong; `file` and `field` (or `line`) name it."""
