"""A live server on a rig file, and the virtual-asi rig the fault tests pull the cable of."""

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

from rigcal.config import Settings
from tests.conftest import LiveServer

# One rig: the virtual rig behind the ASI emulator on a pty; its stage is the real AsiStage "asi-stage".
ASI_PTY_RIG = '[[rig]]\nid = "asi"\nkind = "virtual-asi"\nline = "pty"\n'


def start_rig_file_server(*, root: Path, text: str = ASI_PTY_RIG) -> LiveServer:
    """Write a rig file under root and start a LiveServer on it (data in root/data)."""
    (root / "rig.toml").write_text(text)
    return LiveServer(Settings(data_dir=root / "data", rig_config=root / "rig.toml")).start()


def find_stage_line(server: LiveServer, *, rig_id: str = "asi", stage: str = "asi-stage"):
    """Return the emulated line of a rig's stage (the test hook to the emulator)."""
    return server.state.rigs.get(rig_id).oracle.lines[stage]


@contextmanager
def serve_asi_rig(*, root: Path) -> Iterator[tuple[LiveServer, httpx.Client]]:
    """Run a server on the virtual-asi pty rig under root and yield it with a client; stop it afterwards."""
    server = start_rig_file_server(root=root)
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            yield server, client
    finally:
        server.stop()
