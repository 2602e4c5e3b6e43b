"""Live view and progress streams fan out from one producer each (HTTP, server-sent events).

What is counted is work done, not time: camera snaps (through the camera's frame listeners, the same
hook the live feed uses) and SQL statements (through SQLAlchemy's engine events).
"""

import json
import threading
import time
from datetime import datetime

import httpx
from sqlalchemy import event

from rigcal.jobs.runner import job_topic
from rigcal.jobs.streams import PROGRESS_INTERVAL_S
from tests.api.test_rig_reads import LockHolder
from tests.conftest import wait_for_job

RIG = "virtual"


def read_events(response, *, until: str, seen: list, first: threading.Event | None = None) -> None:
    """Collect (event, data) pairs from an SSE response until an event named `until`."""
    name = None
    for line in response.iter_lines():
        if line.startswith("event:"):
            name = line.split(":", 1)[1].strip()
        elif line.startswith("data:") and name:
            seen.append((name, json.loads(line.split(":", 1)[1])))
            if first is not None:
                first.set()
            if name == until:
                return
            name = None


class SnapCounter:
    """Count the camera's snaps (every snap reaches the camera's frame listeners)."""

    def __init__(self, camera) -> None:
        self.count, self._camera = 0, camera
        camera.frame_listeners.append(self._on_frame)

    def _on_frame(self, _frame, _started_s) -> None:
        self.count += 1

    def close(self) -> None:
        self._camera.frame_listeners.remove(self._on_frame)


def watch_live(url: str, *, stop: threading.Event, on_frame) -> None:
    """Follow the live stream as the browser does, fetching each announced frame by `seq`, until `stop`.

    `on_frame(data, png)` gets each `frame` event's data and the PNG response.
    """
    with httpx.Client(base_url=url, timeout=20) as client, \
            client.stream("GET", f"/api/v1/rigs/{RIG}/camera/events") as resp:
        name = None
        for line in resp.iter_lines():
            if line.startswith("event:"):
                name = line.split(":", 1)[1].strip()
            elif line.startswith("data:") and name == "frame":
                data = json.loads(line.split(":", 1)[1])
                on_frame(data, client.get(f"/api/v1/rigs/{RIG}/camera/frame.png", params={"seq": data["seq"]}))
                if stop.is_set():
                    return


def test_viewers_share_one_grab_loop_and_fetch_frames_without_snapping(server):
    camera = server.state.rigs.get(RIG).camera
    feed = server.state.rigs.get(RIG).feed
    snaps = SnapCounter(camera)
    stop, fetched = threading.Event(), [{} for _ in range(4)]

    def viewer(mine: dict) -> None:
        def keep(data: dict, png) -> None:
            assert png.status_code == 200 and png.headers["content-type"] == "image/png"
            mine[data["seq"]] = png.content
        watch_live(server.url, stop=stop, on_frame=keep)

    threads = [threading.Thread(target=viewer, args=(mine,), daemon=True) for mine in fetched]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 60
    while min(len(m) for m in fetched) < 4 and time.monotonic() < deadline:
        time.sleep(0.05)
    stop.set()
    for t in threads:
        t.join(20)
    grabbed, snapped = feed.grabs, snaps.count
    snaps.close()
    frames_fetched = sum(len(m) for m in fetched)
    assert frames_fetched >= 16
    # One loop for all four: each frame was snapped once, whoever fetched it.
    assert snapped == grabbed and snapped <= max(len(m) for m in fetched) + 2, (snapped, frames_fetched)
    common = set.intersection(*(set(m) for m in fetched))
    assert common, "the viewers were shown the same frames"
    assert all(len({m[seq] for m in fetched}) == 1 for seq in common), "one PNG per frame for everyone"
    time.sleep(3 * feed.interval_s)
    assert feed.viewers == 0
    idle = feed.grabs
    time.sleep(3 * feed.interval_s)
    assert feed.grabs == idle, "nobody watches: nothing is grabbed"


def test_concurrent_frame_requests_share_snaps(server):
    camera = server.state.rigs.get(RIG).camera
    snaps = SnapCounter(camera)
    barrier, answers = threading.Barrier(8), []

    def ask() -> None:
        with httpx.Client(base_url=server.url, timeout=20) as client:
            barrier.wait()
            answers.append(client.get(f"/api/v1/rigs/{RIG}/camera/frame.png"))

    threads = [threading.Thread(target=ask) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    snaps.close()
    assert [a.status_code for a in answers] == [200] * 8
    # Requests that arrive while a snap runs wait for the next one, which serves them all.
    assert snaps.count <= 3, f"{snaps.count} snaps for 8 concurrent requests"


def test_fifty_progress_listeners_read_nothing_from_the_database(server):
    rig = server.state.rigs.get(RIG)
    statements = []
    event.listen(server.state.engine, "before_cursor_execute", lambda *a: statements.append(a[2]))
    with httpx.Client(base_url=server.url, timeout=30) as client:
        # The job blocks on the stage (held below), so the job itself stores nothing meanwhile.
        with LockHolder(rig.stage._lock):
            job_id = client.post(f"/api/v1/rigs/{RIG}/capture-sequences",
                                 json={"plan": "serpentine", "columns": 2, "rows": 1}).json()["job_id"]
            streams = [{"seen": [], "first": threading.Event()} for _ in range(50)]

            def listen(mine: dict) -> None:
                with httpx.Client(base_url=server.url, timeout=30) as own, \
                        own.stream("GET", f"/api/v1/jobs/{job_id}/events") as resp:
                    read_events(resp, until="end", seen=mine["seen"], first=mine["first"])

            threads = [threading.Thread(target=listen, args=(s,), daemon=True) for s in streams]
            connecting = len(statements)
            for t in threads:
                t.start()
            assert all(s["first"].wait(20) for s in streams), "every listener got the current state"
            time.sleep(0.2)  # the 50 first reads settle
            before = len(statements)
            job_reads = [sql for sql in statements[connecting:before] if "FROM jobs" in sql]
            time.sleep(1.0)  # polling listeners would read ~500 times here
            during = len(statements) - before
        for t in threads:
            t.join(30)
        job = wait_for_job(client, job_id)
    assert during <= 2, f"{during} SQL statements while 50 listeners waited: {statements[before:before + 4]}"
    assert len(job_reads) == 50, f"{len(job_reads)} reads of the job for 50 listeners connecting (one each)"
    assert job["state"] == "succeeded"
    for s in streams:
        names = [name for name, _ in s["seen"]]
        assert names[0] == "progress" and names[-1] == "end", names
        assert s["seen"][-1][1]["state"] == "succeeded" and s["seen"][-1][1]["result"]["frames"] == 2
        progress = [data["progress"] for _, data in s["seen"]]
        assert progress == sorted(progress), "progress never goes backwards"


def test_during_a_capture_viewers_and_frame_requests_share_the_jobs_own_frames_at_the_busy_rate(server):
    rig = server.state.rigs.get(RIG)
    stop, announced, first = threading.Event(), [[] for _ in range(3)], [threading.Event() for _ in range(3)]

    def viewer(mine: list, seen_first: threading.Event) -> None:
        def keep(data: dict, png) -> None:
            mine.append((data["seq"], data["started_at"], png.content))
            seen_first.set()
        watch_live(server.url, stop=stop, on_frame=keep)

    threads = [threading.Thread(target=viewer, args=pair, daemon=True) for pair in zip(announced, first)]
    for t in threads:
        t.start()
    assert all(f.wait(20) for f in first), "every viewer saw the idle loop's frame"
    with httpx.Client(base_url=server.url, timeout=30) as client:
        snaps = []  # (snapping thread, rig holder) of every snap
        listener = lambda *_: snaps.append((threading.current_thread().name, rig.lease.holder or ""))
        rig.camera.frame_listeners.append(listener)
        job_id = client.post(f"/api/v1/rigs/{RIG}/capture-sequences",
                             json={"plan": "serpentine", "columns": 6, "rows": 4}).json()["job_id"]
        asked = []
        while client.get(f"/api/v1/jobs/{job_id}").json()["state"] in ("queued", "running"):
            asked.append(client.get(f"/api/v1/rigs/{RIG}/camera/frame.png"))  # a fresh frame, no seq
        rig.camera.frame_listeners.remove(listener)
        job = wait_for_job(client, job_id)
    stop.set()
    for t in threads:
        t.join(20)
    assert job["state"] == "succeeded" and job["result"]["frames"] == 24
    assert asked and all(a.status_code == 200 for a in asked)
    # While the job held the rig, its snaps served the viewers and the requests: the loop added none (one may
    # have begun just before the job took the rig).
    held = [thread for thread, holder in snaps if holder.startswith("job")]
    assert held.count(f"live-{RIG}") <= 1 and len(held) >= 24, held
    start, end = (datetime.fromisoformat(job[k]).timestamp() for k in ("started_at", "finished_at"))
    during = [[(seq, at) for seq, at, _ in mine if start <= at <= end] for mine in announced]
    assert during[0] and all(d == during[0] for d in during), "every viewer was announced the same frames"
    gaps_s = [b[1] - a[1] for a, b in zip(during[0], during[0][1:])]
    assert all(gap >= 1.0 - 1e-3 for gap in gaps_s), f"at most 1 frame/s shown while the job runs: {gaps_s}"
    assert all(len({png for seq, _, png in mine if seq == s} | {png for seq, _, png in announced[0] if seq == s}) == 1
               for mine in announced for s, _ in during[0]), "one PNG per frame for everyone"


def test_a_progress_listener_is_handed_the_newest_state_at_most_four_times_a_second(server):
    rig, runner = server.state.rigs.get(RIG), server.state.runner
    seen, first = [], threading.Event()
    with httpx.Client(base_url=server.url, timeout=30) as client:
        with LockHolder(rig.stage._lock):  # the job waits on the stage: only the test publishes meanwhile
            job_id = client.post(f"/api/v1/rigs/{RIG}/capture-sequences",
                                 json={"plan": "serpentine", "columns": 2, "rows": 1}).json()["job_id"]

            def listen() -> None:
                with httpx.Client(base_url=server.url, timeout=30) as own, \
                        own.stream("GET", f"/api/v1/jobs/{job_id}/events") as resp:
                    read_events(resp, until="end", seen=seen, first=first)

            listener = threading.Thread(target=listen, daemon=True)
            listener.start()
            assert first.wait(20)
            stored = runner.get(job_id=job_id)
            started_s = time.monotonic()
            for _ in range(100):  # a hundred stored changes in quick succession, as a fast job makes
                runner.bus.publish(job_topic(job_id), stored)
                time.sleep(0.005)
            elapsed_s = time.monotonic() - started_s
            handed = len(seen) - 1
        listener.join(30)  # released: the job runs to its end
        job = wait_for_job(client, job_id)
    # However slow the machine, a paced stream cannot have been handed more than one state per interval.
    assert handed <= 2 + elapsed_s / PROGRESS_INTERVAL_S, f"{handed} events for 100 changes in {elapsed_s:.2f} s"
    assert job["state"] == "succeeded" and seen[-1][0] == "end" and seen[-1][1]["state"] == "succeeded"
