"""Jobs: state, progress stream (SSE), cancel."""

import asyncio
import json

from fastapi import APIRouter, Depends
from fastapi.responses import StreamingResponse

from rigcal.api.deps import AppState, get_state
from rigcal.api.schemas import ErrorRead, JobRead
from rigcal.jobs.states import TERMINAL, JobState

router = APIRouter(prefix="/jobs", tags=["jobs"])
ERRORS = {404: {"model": ErrorRead}, 409: {"model": ErrorRead}}
POLL_S = 0.1


@router.get("/{job_id}", response_model=JobRead, responses=ERRORS)
def read_job(job_id: str, state: AppState = Depends(get_state)) -> JobRead:
    """A job's state, progress, message, result and error."""
    return JobRead.model_validate(state.runner.get(job_id=job_id))


@router.post("/{job_id}/cancel", response_model=JobRead, responses=ERRORS)
def create_job_cancel(job_id: str, state: AppState = Depends(get_state)) -> JobRead:
    """Ask a job to stop; it takes effect at its next step."""
    return JobRead.model_validate(state.runner.cancel(job_id=job_id))


@router.get("/{job_id}/events", responses={200: {"content": {"text/event-stream": {}}}, **ERRORS})
async def read_job_events(job_id: str, state: AppState = Depends(get_state)) -> StreamingResponse:
    """Server-sent events: one `progress` event per change, then `end` once the job is finished."""
    state.runner.get(job_id=job_id)  # 404 before the stream starts
    return StreamingResponse(_job_events(state, job_id), media_type="text/event-stream",
                             headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})


async def _job_events(state: AppState, job_id: str):
    last = None
    while True:
        job = await asyncio.to_thread(state.runner.get, job_id=job_id)
        body = JobRead.model_validate(job).model_dump(mode="json")
        snapshot = (body["state"], body["progress"], body["message"], json.dumps(body["result"], sort_keys=True))
        if snapshot != last:
            last = snapshot
            yield f"event: progress\ndata: {json.dumps(body)}\n\n"
        if JobState(body["state"]) in TERMINAL:
            yield f"event: end\ndata: {json.dumps(body)}\n\n"
            return
        await asyncio.sleep(POLL_S)
