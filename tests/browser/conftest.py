"""Browser-test fixtures: the real RigCal server in a subprocess, and Debian's Chromium for Playwright.

The server runs as `python -m rigcal.cli serve` exactly as a lab would start it, on a free loopback
port, with its data in a temporary directory, so the tests exercise the shipped frontend against the
shipped backend and leave nothing behind.
"""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

# The page's widest point against the viewport, and where a control sits (its bottom edge, px).
LAYOUT_JS = """(selector) => {
  const node = document.querySelector(selector);
  const box = node.getBoundingClientRect();
  return {scroll: document.documentElement.scrollWidth, width: window.innerWidth, bottom: box.bottom,
          right: box.right, shown: box.width > 0 && box.height > 0};
}"""

CHROMIUM = "/usr/bin/chromium"
# Offline and sandbox-free (tests run as root); docs/testing.md says why.
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
]
STARTUP_TIMEOUT_S = 30.0


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    """Launch Debian's Chromium; Playwright's own browser download is never used."""
    return {**browser_type_launch_args, "executable_path": CHROMIUM, "args": CHROMIUM_ARGS}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _healthy(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2) as response:
            return response.status == 200 and json.load(response).get("status") == "ok"
    except (OSError, ValueError):
        return False


def _wait_for_health(proc: subprocess.Popen, base: str, log: Path) -> None:
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"server exited with {proc.returncode}:\n{log.read_text()[-4000:]}")
        if _healthy(f"{base}/api/v1/health"):
            return
        time.sleep(0.2)
    pytest.fail(f"server not healthy after {STARTUP_TIMEOUT_S} s:\n{log.read_text()[-4000:]}")


class ServerProcess:
    """`rigcal serve` in a subprocess on a fixed port and data directory; stop() and start() again restart it
    for real (same port, same database), as a lab PC's server would be restarted."""

    def __init__(self, data_dir: Path, port: int | None = None):
        self.data_dir = data_dir
        self.port = port or _free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = data_dir / "server.log"
        self.proc: subprocess.Popen | None = None

    def start(self) -> "ServerProcess":
        env = {**os.environ, "RIGCAL_DATA_DIR": str(self.data_dir)}
        cmd = [sys.executable, "-m", "rigcal.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port)]
        with self.log.open("ab") as out:
            self.proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
        _wait_for_health(self.proc, self.base, self.log)
        return self

    def stop(self, *, kill: bool = False) -> None:
        """Terminate (or, with kill, SIGKILL as a crash would) and wait until the port is free."""
        if self.proc is None:
            return
        self.proc.kill() if kill else self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc = None


def own_server_fixtures(data_dir_name: str):
    """Return the two module fixtures of a module whose pages need a server of their own (a fresh database, or
    restarts that must not disturb the session's server): `own_server`, the started ServerProcess (stop() and
    start() restart it for real), and `browser_context_args`, pointing the module's pages at it.

    A module takes both by name: `own_server, browser_context_args = own_server_fixtures("guide-data")`.
    """

    @pytest.fixture(scope="module", name="own_server")
    def _own_server(tmp_path_factory):
        process = ServerProcess(tmp_path_factory.mktemp(data_dir_name)).start()
        yield process
        process.stop()

    @pytest.fixture(scope="module", name="browser_context_args")
    def _browser_context_args(own_server):
        return {"base_url": own_server.base}

    return _own_server, _browser_context_args


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """Start the server, wait for /api/v1/health, yield its base URL, stop it at the end."""
    process = ServerProcess(tmp_path_factory.mktemp("rigcal-data")).start()
    try:
        yield process.base
    finally:
        process.stop()


@pytest.fixture(scope="session")
def base_url(server):
    """Playwright resolves page.goto("/") against this."""
    return server


def api_call(server: str, method: str, path: str, body: dict | None = None):
    """GET/POST JSON against the server directly; returns (status, body)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(f"{server}/api/v1{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=10) as response:
            return response.status, json.load(response)
    except urllib.error.HTTPError as err:
        return err.code, json.load(err)


@pytest.fixture
def api(server):
    """GET/POST JSON against the server directly, to check what the page shows."""
    return lambda method, path, body=None: api_call(server, method, path, body)
