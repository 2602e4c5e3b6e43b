"""Fiji / BigStitcher TileConfiguration.txt: the tiles and their positions in pixels, read (converted to µm)
and written (the frames' fitted positions, as TileConfiguration.registered.txt)."""

import re
from collections.abc import Iterable

from rigcal.formats.bundle_files import check_relative_path
from rigcal.formats.bundle_meta import ManifestRow
from rigcal.formats.errors import BundleTooLargeError, FormatError
from rigcal.formats.text_cells import decode_text, parse_number

FIJI_FILES = ("TileConfiguration.txt", "TileConfiguration.registered.txt")
_DIM = re.compile(r"dim\s*=\s*(\S*)")
_POSITION = re.compile(r"\(\s*([^,()]*?)\s*,\s*([^,()]*?)\s*\)")


def find_tile_configuration(*, names: frozenset[str]) -> str | None:
    """Return the tile configuration file at the bundle's root (the plain one first), if any.

    The plain file holds the positions the acquisition asked for; the registered one holds Fiji's own
    estimate of where the tiles landed, which has the stage's errors already taken out. The calibration
    measures those errors, so it reads the registered file only when the plain one is absent
    (docs/capture-bundle.md).
    """
    return next((name for name in FIJI_FILES if name in names), None)


def parse_tile_configuration(*, data: bytes, file: str, um_per_px: float, max_rows: int) -> list[ManifestRow]:
    """Read `dim = 2` and the `file; ; (x, y)` lines (pixels) as manifest rows in µm, in line order."""
    rows: list[ManifestRow] = []
    has_dim = False
    for line, raw in enumerate(decode_text(data=data, file=file).splitlines(), start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        if not has_dim:
            match = _DIM.fullmatch(text)
            if match is None:
                raise FormatError(f"{file} line {line}: expected 'dim = 2' before the tiles, got {text!r}",
                                  file=file, line=line, field="dim")
            if match.group(1) != "2":
                raise FormatError(f"{file} line {line}: dim is {match.group(1)!r}; only 2-D tile "
                                  f"configurations (dim = 2) are read", file=file, line=line, field="dim")
            has_dim = True
            continue
        rows.append(_parse_tile(text=text, file=file, line=line, index=len(rows), um_per_px=um_per_px))
        if len(rows) > max_rows:
            raise BundleTooLargeError(f"{file} lists more than {max_rows} tiles", file=file, line=line)
    if not has_dim:
        raise FormatError(f"{file} has no 'dim = 2' line", file=file, line=1, field="dim")
    if not rows:
        raise FormatError(f"{file} lists no tiles", file=file)
    return rows


def _parse_tile(*, text: str, file: str, line: int, index: int, um_per_px: float) -> ManifestRow:
    parts = [part.strip() for part in text.split(";")]
    if len(parts) != 3:
        raise FormatError(f"{file} line {line}: expected 'file; ; (x, y)', got {text!r}", file=file, line=line)
    name, series, position = parts
    if series:
        raise FormatError(f"{file} line {line}: multi-series tiles ({series!r}) are not read; give one image "
                          f"file per tile", file=file, line=line, field="series")
    tile = check_relative_path(name=name, what="tile", file=file, line=line, field="file")
    match = _POSITION.fullmatch(position)
    if match is None:
        raise FormatError(f"{file} line {line}: the position must be (x, y) in pixels, got {position!r}",
                          file=file, line=line, field="position")
    x_px = parse_number(text=match.group(1), file=file, line=line, field="x")
    y_px = parse_number(text=match.group(2), file=file, line=line, field="y")
    return ManifestRow(line=line, index=index, file=tile, x_um=x_px * um_per_px, y_um=y_px * um_per_px)


def write_tile_configuration(*, tiles: Iterable[tuple[str, float, float]], origin: str) -> str:
    """Return a 2-D TileConfiguration text: one `file; ; (x, y)` line per (file, x_px, y_px), to 0.001 px.

    `origin` says in the header comment where the positions come from.
    """
    lines = ["# Define the number of dimensions we are working on", "dim = 2", "",
             f"# Define the image coordinates (in pixels), {origin}"]
    lines += [f"{name}; ; ({x_px:.3f}, {y_px:.3f})" for name, x_px, y_px in tiles]
    return "\n".join(lines) + "\n"
