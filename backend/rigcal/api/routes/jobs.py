"""Jobs: state, progress stream (SSE), cancel."""

import json
import weakref

from fastapi import APIRouter, Depends
from sse_starlette import EventSourceResponse

from rigcal.api.deps import AppState, get_state
from rigcal.api.schemas.base import error_responses
from rigcal.api.schemas.jobs import JobRead
from rigcal.jobs.states import TERMINAL, JobState
from rigcal.jobs.streams import follow_job

router = APIRouter(prefix="/jobs", tags=["jobs"])
ERRORS = error_responses(404, 409)


@router.get("/{job_id}", response_model=JobRead, responses=ERRORS)
def read_job(job_id: str, state: AppState = Depends(get_state)) -> JobRead:
    """A job's state, progress, message, result and error."""
    return JobRead.model_validate(state.runner.get(job_id=job_id))


@router.post("/{job_id}/cancel", response_model=JobRead, responses=ERRORS)
def create_job_cancel(job_id: str, state: AppState = Depends(get_state)) -> JobRead:
    """Ask a job to stop; it takes effect at its next step."""
    return JobRead.model_validate(state.runner.cancel(job_id=job_id))


@router.get("/{job_id}/events", responses={200: {"content": {"text/event-stream": {}}}, **ERRORS})
async def read_job_events(job_id: str, state: AppState = Depends(get_state)) -> EventSourceResponse:
    """Server-sent events: `progress` with the newest stored state (at most 4 a second), then `end` once finished."""
    jobs = follow_job(runner=state.runner, job_id=job_id)
    first = await anext(jobs)  # subscribes, then reads the job once: 404 before the stream starts
    return EventSourceResponse(_job_events(first, jobs), ping=15,
                               headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})


# Every listener of a job is handed the same stored record: it is encoded once for all of them.
_ENCODED: "weakref.WeakKeyDictionary[object, str]" = weakref.WeakKeyDictionary()


def _encode(job) -> str:
    body = _ENCODED.get(job)
    if body is None:
        body = _ENCODED[job] = json.dumps(JobRead.model_validate(job).model_dump(mode="json"))
    return body


async def _job_events(first, jobs):
    job = first
    try:
        while True:
            body = _encode(job)
            yield {"event": "progress", "data": body}
            if JobState(job.state) in TERMINAL:
                yield {"event": "end", "data": body}
                return
            job = await anext(jobs)
    finally:
        await jobs.aclose()  # leaves the bus topic at once
