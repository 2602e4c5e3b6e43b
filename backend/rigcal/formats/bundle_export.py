"""Writing a capture bundle (docs/capture-bundle.md): stored frames' PNGs and positions, with the capture's
meta, into a ZIP of capture.json, manifest.csv and the frames that parse_bundle_zip reads back."""

import csv
import io
import json
import zipfile
from pathlib import PurePosixPath
from typing import NamedTuple

from rigcal.formats.bundle_files import check_relative_path
from rigcal.formats.bundle_meta import (
    CAPTURE_FILE,
    FORMAT,
    MANIFEST_FILE,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    RESERVED_KEYS,
)
from rigcal.formats.errors import FormatError


class ExportFrame(NamedTuple):
    """A stored frame to write into a bundle: its PNG bytes and positions in µm."""

    file_name: str
    png: bytes
    x_um: float
    y_um: float
    z_um: float | None = None
    x_meas_um: float | None = None
    y_meas_um: float | None = None


def _export_names(frames: list[ExportFrame]) -> list[str]:
    """Each stored frame's name with a .png suffix (the store keeps PNG), unique and safe."""
    names: list[str] = []
    for i, frame in enumerate(frames):
        try:
            path = PurePosixPath(check_relative_path(name=frame.file_name, what="frame", file=frame.file_name))
            name = str(path if path.suffix.lower() == ".png" else path.with_suffix(".png"))
        except FormatError:
            name = f"frames/frame_{i:04d}.png"
        n = 0
        while name in names or name in (CAPTURE_FILE, MANIFEST_FILE):
            n += 1
            name = f"frames/frame_{i:04d}_{n}.png"
        names.append(name)
    return names


def _cell(value) -> str:
    return "" if value is None else repr(float(value))


def write_bundle_zip(*, meta: dict, frames: list[ExportFrame]) -> bytes:
    """Write capture.json, manifest.csv and the PNG frames into a ZIP that parse_bundle_zip reads back."""
    capture = {key: value for key, value in meta.items() if key not in RESERVED_KEYS} | {"format": FORMAT}
    columns = list(REQUIRED_COLUMNS)
    if any(frame.z_um is not None for frame in frames):
        columns.append(OPTIONAL_COLUMNS[0])
    if any(frame.x_meas_um is not None for frame in frames):
        columns += list(OPTIONAL_COLUMNS[1:])
    names = _export_names(frames)
    manifest = io.StringIO()
    writer = csv.writer(manifest, lineterminator="\n")
    writer.writerow(columns)
    for index, (frame, name) in enumerate(zip(frames, names)):
        cells = {"index": str(index), "file": name, **{c: _cell(getattr(frame, c)) for c in columns[2:]}}
        writer.writerow([cells[column] for column in columns])
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(CAPTURE_FILE, json.dumps(capture, indent=2, ensure_ascii=False) + "\n")
        archive.writestr(MANIFEST_FILE, manifest.getvalue())
        for frame, name in zip(frames, names):
            archive.writestr(name, frame.png, compress_type=zipfile.ZIP_STORED)
    return buffer.getvalue()
