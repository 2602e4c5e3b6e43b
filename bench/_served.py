"""A `rigcal serve` process for benchmarks that measure the app from outside, over HTTP, as a lab runs it."""

import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """Return a free TCP port on loopback."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Server:
    """`python -m rigcal.cli serve` on a free port with a fresh data dir."""

    def __init__(self, *, time_scale: float) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="rigcal-bench-"))
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "RIGCAL_DATA_DIR": str(self.dir / "data"),
               "RIGCAL_VIRTUAL_TIME_SCALE": str(time_scale), "PYTHONPATH": str(ROOT / "backend")}
        self.log = (self.dir / "server.log").open("wb")
        self.proc = subprocess.Popen([sys.executable, "-m", "rigcal.cli", "serve", "--port", str(self.port)],
                                     env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/api/v1/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        raise RuntimeError(f"server did not start; see {self.dir / 'server.log'}")

    def cpu_s(self) -> float:
        """Return the server process's CPU time so far (user + system, all threads)."""
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self) -> None:
        """Stop the server."""
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()


def sse_events(response):
    """Yield (event, data) pairs of a server-sent event stream."""
    name = None
    for line in response.iter_lines():
        if line.startswith("event:"):
            name = line.split(":", 1)[1].strip()
        elif line.startswith("data:") and name:
            yield name, json.loads(line.split(":", 1)[1])
            name = None


def load() -> str:
    """Return the 1/5/15-minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())
