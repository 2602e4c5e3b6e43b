"""What a job's server-sent event stream carries: the job's stored changes, off the bus.

The stream is a subscriber of one producer (the job's runner thread); it never reads the database in a
loop. A rig's live frames stream the same way (`services/rig_ops.py: follow_frames`).
"""

import asyncio
from collections.abc import AsyncIterator

from rigcal.jobs.runner import JobRunner, job_topic
from rigcal.jobs.states import TERMINAL, JobState

# A listener is handed the newest state at most 4 times a second: a capture stores ~16 changes a second,
# and fifty listeners handed each one cost the capture a third of its rate (docs/bench-viewers.md).
PROGRESS_INTERVAL_S = 0.25
_ORDER = {"queued": 0, "running": 1}


def _rank(job) -> tuple[int, float]:
    """Order job snapshots: states only advance and progress never goes back (see JobRunner._report)."""
    return _ORDER.get(job.state, 2), job.progress


async def follow_job(*, runner: JobRunner, job_id: str,
                     interval_s: float = PROGRESS_INTERVAL_S) -> AsyncIterator:
    """Yield the job as stored now, then its newest stored version at most every `interval_s`, until it is finished."""
    with runner.bus.subscribe(job_topic(job_id)) as sub:
        # Subscribed first, read second: no change can fall between the two.
        job = await asyncio.to_thread(runner.get, job_id=job_id)
        yield job
        while JobState(job.state) not in TERMINAL:
            # Changes stored meanwhile collapse into the newest: the bus keeps one value per subscriber.
            await asyncio.sleep(interval_s)
            _, newer = await sub.next_value()
            if _rank(newer) >= _rank(job):  # a value published just before the read may be older
                job = newer
                yield job
