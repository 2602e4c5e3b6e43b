"""Viewers benchmark: what live-view viewers and progress listeners cost a capture, and /health during a long move.

One `rigcal serve` process on the default virtual rig (a subprocess, as a lab runs it); the viewers and
listeners are threads of this process, each with its own HTTP connection, doing what the browser does:
  - a stream viewer follows GET camera/events and fetches each announced frame by `seq` (the live view);
  - a polling viewer asks GET camera/frame.png every 0.5 s, one request at a time (what the live view did
    before the shared grab loop, and what rig software may still do);
  - a progress listener follows GET jobs/{id}/events to the end.
It prints
  1. capture throughput (frames/s of the paper's 41-frame capture, from the job's own start and end times)
     with 4 and 20 stream viewers, 4 polling viewers and 50 progress listeners; in every round each loaded
     capture is paired with an unloaded one run next to it (which goes first alternates between rounds, so
     a drifting machine load favours neither), and given as the ratio to its pair (median over rounds),
     with the frames each viewer was shown per second of the capture (the live view's rate during a job);
  2. GET /health and GET /rigs/{id} latency while idle and during a 10 mm move that takes real time
     (RIGCAL_VIRTUAL_TIME_SCALE, default 1.0: 5 s of simulated travel take 5 s), median and max.
The machine is shared: the load average is printed before, during and after; compare ratios, not seconds.

Run:   .venv/bin/python bench/viewers.py [--rounds 5] [--time-scale 1.0] [--client-nice 19]
"""

import argparse
import os
import platform
import statistics
import sys
import threading
import time
from datetime import datetime

import httpx
from _served import Server, load, sse_events

RIG = "virtual"
CLIENT_NICE = 19
CAPTURE = {"plan": "paper", "x0_um": 0.0, "y0_um": 0.0}


def as_client() -> None:
    """Lower this thread's priority to nice CLIENT_NICE (Linux: per thread).

    Fifty runnable client threads would otherwise take fifty shares of the two cores from the server's
    one capture thread; in a lab the viewers are browsers on other machines. The server's own work for
    them is what is measured (and printed as CPU per frame).
    """
    if CLIENT_NICE:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), CLIENT_NICE)


def stream_viewer(url: str, stop: threading.Event, counts: list) -> None:
    """Follow the live stream and fetch each announced frame, as the browser's live view does."""
    as_client()
    with httpx.Client(base_url=url, timeout=30) as client, \
            client.stream("GET", f"/api/v1/rigs/{RIG}/camera/events") as resp:
        for name, data in sse_events(resp):
            if stop.is_set():
                return
            if name == "frame":
                client.get(f"/api/v1/rigs/{RIG}/camera/frame.png", params={"seq": data["seq"]})
                counts.append(1)


def polling_viewer(url: str, stop: threading.Event, counts: list) -> None:
    """Ask for a fresh frame every 0.5 s, one request at a time."""
    as_client()
    with httpx.Client(base_url=url, timeout=30) as client:
        while not stop.is_set():
            started = time.monotonic()
            client.get(f"/api/v1/rigs/{RIG}/camera/frame.png")
            counts.append(1)
            stop.wait(max(0.0, 0.5 - (time.monotonic() - started)))


def progress_listener(url: str, job_id: str, counts: list) -> None:
    """Follow a job's progress stream to its end."""
    as_client()
    with httpx.Client(base_url=url, timeout=120) as client, \
            client.stream("GET", f"/api/v1/jobs/{job_id}/events") as resp:
        for name, _ in sse_events(resp):
            counts.append(1)
            if name == "end":
                return


def run_capture(client: httpx.Client, *, listeners: int = 0) -> tuple[float, int]:
    """Run the paper capture; return (frames per second, events the listeners received)."""
    job_id = client.post(f"/api/v1/rigs/{RIG}/capture-sequences", json=CAPTURE).json()["job_id"]
    counts: list = []
    threads = [threading.Thread(target=progress_listener, args=(str(client.base_url), job_id, counts), daemon=True)
               for _ in range(listeners)]
    for t in threads:
        t.start()
    while True:
        job = client.get(f"/api/v1/jobs/{job_id}").json()
        if job["state"] in ("succeeded", "failed", "cancelled", "interrupted"):
            break
        time.sleep(0.25)
    for t in threads:
        t.join(30)
    if job["state"] != "succeeded":
        raise RuntimeError(f"capture {job_id} ended {job['state']}: {job['message']}")
    detail = client.get(f"/api/v1/captures/{job['result']['capture_id']}").json()
    frames = len(detail["frames"])
    seconds = job_seconds(client, job_id)
    return frames / seconds, len(counts)


def job_seconds(client: httpx.Client, job_id: str) -> float:
    """Return a job's run time from its stored start and finish (server clock)."""
    job = client.get(f"/api/v1/jobs/{job_id}").json()
    start = datetime.fromisoformat(job["started_at"]) if job.get("started_at") else None
    end = datetime.fromisoformat(job["finished_at"]) if job.get("finished_at") else None
    if start is None or end is None:
        raise RuntimeError("the job record has no started_at/finished_at")
    return (end - start).total_seconds()


def with_viewers(client: httpx.Client, *, kind: str, n: int) -> tuple[float, int]:
    """Run the capture while n viewers of a kind watch; return (frames/s, frames the viewers fetched)."""
    stop, counts = threading.Event(), []
    target = stream_viewer if kind == "stream" else polling_viewer
    threads = [threading.Thread(target=target, args=(str(client.base_url), stop, counts), daemon=True)
               for _ in range(n)]
    for t in threads:
        t.start()
    time.sleep(1.0 if n else 0.0)  # viewers connected and watching before the capture starts
    fetched_before = len(counts)
    rate, _ = run_capture(client)
    fetched = len(counts) - fetched_before
    stop.set()
    for t in threads:
        t.join(10)
    return rate, fetched


def latency_ms(client: httpx.Client, path: str, *, n: int) -> list[float]:
    """Return n request latencies of a GET, in ms."""
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        client.get(path).raise_for_status()
        out.append((time.perf_counter() - t0) * 1000.0)
    return out


CONFIGS = [("4 stream viewers", "stream", 4, 0), ("20 stream viewers", "stream", 20, 0),
           ("4 polling viewers", "poll", 4, 0), ("50 progress listeners", "stream", 0, 50)]


def measure(client: httpx.Client, server: Server, *, kind: str, viewers: int, listeners: int) -> dict:
    """Run one capture under a load; return its rate, what was delivered, and CPU per captured frame."""
    server_cpu0, client_cpu0 = server.cpu_s(), time.process_time()
    if listeners:
        rate, got = run_capture(client, listeners=listeners)
    else:
        rate, got = with_viewers(client, kind=kind, n=viewers)
    watchers = viewers or listeners
    return {"rate": rate, "got": got, "per_watcher_hz": got / watchers * rate / 41 if watchers else 0.0,
            "server_cpu": (server.cpu_s() - server_cpu0) / 41, "client_cpu": (time.process_time() - client_cpu0) / 41}


def bench_throughput(*, rounds: int) -> None:
    """Section 1: rounds of every configuration, each loaded capture paired with an unloaded one."""
    server = Server(time_scale=0.0)
    runs: dict[str, list[dict]] = {name: [] for name, *_ in [("0 viewers",), *CONFIGS]}
    ratios: dict[str, list[float]] = {name: [] for name, *_ in CONFIGS}
    try:
        with httpx.Client(base_url=server.url, timeout=120) as client:
            run_capture(client)  # warm-up (imports, caches, first database pages)
            for r in range(rounds):
                for name, kind, viewers, listeners in CONFIGS:
                    pair = [("0 viewers", "stream", 0, 0), (name, kind, viewers, listeners)]
                    done = {}
                    for label, *load_args in pair if r % 2 == 0 else pair[::-1]:
                        done[label] = measure(client, server, kind=load_args[0], viewers=load_args[1],
                                              listeners=load_args[2])
                        runs[label].append(done[label])
                    ratios[name].append(done[name]["rate"] / done["0 viewers"]["rate"])
                    print(f"  round {r + 1}: {name:22s} {done[name]['rate']:6.3f} frames/s vs "
                          f"{done['0 viewers']['rate']:6.3f} unloaded: ratio {ratios[name][-1]:.3f} "
                          f"({done[name]['got']} delivered; server CPU per frame {done[name]['server_cpu']:.3f} s vs "
                          f"{done['0 viewers']['server_cpu']:.3f} s; load {load()})", flush=True)
    finally:
        server.stop()
    print(f"\n1. Paper capture (41 frames), {rounds} rounds; ratio: to the unloaded capture run next to it, median")
    print("(shown/s: frames or events each viewer or listener was handed per second of the capture; CPU: seconds")
    print(" per captured frame, all threads; the clients run on the same two cores as the server, at low priority)")
    print(f"{'configuration':22s} {'frames/s':>9s} {'ratio':>6s} {'min':>6s} {'max':>6s} {'delivered':>9s} "
          f"{'shown/s':>8s} {'server CPU':>10s} {'client CPU':>10s}")
    for name, measured in runs.items():
        got = ratios.get(name, [1.0])
        print(f"{name:22s} {statistics.median(m['rate'] for m in measured):9.3f} {statistics.median(got):6.3f} "
              f"{min(got):6.3f} {max(got):6.3f} {statistics.median(m['got'] for m in measured):9.0f} "
              f"{statistics.median(m['per_watcher_hz'] for m in measured):8.2f} "
              f"{statistics.median(m['server_cpu'] for m in measured):10.3f} "
              f"{statistics.median(m['client_cpu'] for m in measured):10.3f}")


def bench_health_during_move(*, time_scale: float, n: int) -> None:
    """Section 2: /health and GET /rigs/{id} while idle and during a long move."""
    server = Server(time_scale=time_scale)
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            idle = {p: latency_ms(client, p, n=n) for p in ("/api/v1/health", f"/api/v1/rigs/{RIG}")}
            mover = httpx.Client(base_url=server.url, timeout=120)
            result = {}
            t = threading.Thread(target=lambda: result.setdefault("move", mover.post(
                f"/api/v1/rigs/{RIG}/stage/move", json={"x_um": 10000.0, "y_um": 0.0, "relative": True})))
            t0 = time.perf_counter()
            t.start()
            time.sleep(0.3)
            during = {p: [] for p in idle}
            while t.is_alive() and len(during["/api/v1/health"]) < n:
                for p, seen_ms in during.items():
                    seen_ms.extend(latency_ms(client, p, n=1))
                time.sleep(0.02)
            t.join(120)
            move_s = time.perf_counter() - t0
            mover.close()
            reached = result["move"].json()["move"]["reached"]
        print(f"\n2. Read latency, idle and during a 10 mm move of {move_s:.1f} s wall time (time scale {time_scale}; "
              f"move reached: {reached})")
        print(f"{'request':24s} {'idle med ms':>11s} {'idle max':>9s} {'move med ms':>11s} {'move max':>9s} "
              f"{'n move':>7s}")
        for p, idle_ms in idle.items():
            print(f"{'GET ' + p.removeprefix('/api/v1'):24s} {statistics.median(idle_ms):11.2f} {max(idle_ms):9.2f} "
                  f"{statistics.median(during[p]):11.2f} {max(during[p]):9.2f} {len(during[p]):7d}")
    finally:
        server.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--time-scale", type=float, default=float(os.environ.get("RIGCAL_VIRTUAL_TIME_SCALE", "1.0")))
    parser.add_argument("--latency-requests", type=int, default=100)
    parser.add_argument("--client-nice", type=int, default=19, help="niceness of the client threads (0: none)")
    args = parser.parse_args()
    global CLIENT_NICE
    CLIENT_NICE = args.client_nice
    print(f"bench/viewers.py — {args.rounds} rounds; client threads at nice {CLIENT_NICE}; python "
          f"{platform.python_version()}, {os.cpu_count()} CPUs (shared); load average {load()}")
    bench_throughput(rounds=args.rounds)
    bench_health_during_move(time_scale=args.time_scale, n=args.latency_requests)
    print(f"\nload average at the end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
