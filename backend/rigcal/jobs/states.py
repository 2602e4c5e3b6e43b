"""Job states, the transitions allowed between them, and finish reasons."""

from enum import StrEnum


class JobState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"
    INTERRUPTED = "interrupted"


TERMINAL = frozenset({JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED, JobState.INTERRUPTED})

ALLOWED = {
    JobState.QUEUED: {JobState.RUNNING, JobState.CANCELLED, JobState.INTERRUPTED, JobState.FAILED},
    JobState.RUNNING: {JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED, JobState.INTERRUPTED},
}


class FinishReason(StrEnum):
    COMPLETED = "completed"
    CANCEL_REQUESTED = "cancel_requested"
    HALTED = "halted"
    DEVICE_FAULT = "device_fault"
    INVALID_INPUT = "invalid_input"
    ERROR = "error"
    SERVER_RESTART = "server_restart"


def check_transition(*, current: JobState, target: JobState) -> None:
    """Raise ValueError on a transition the state machine does not allow."""
    if target not in ALLOWED.get(current, set()):
        raise ValueError(f"job cannot go from {current} to {target}")
