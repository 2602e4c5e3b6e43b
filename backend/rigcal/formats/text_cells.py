"""Reading the upload formats' text: UTF-8 (a BOM allowed) and the number in a cell, each refusal naming file,
line and field (capture.json, manifest.csv, TileConfiguration.txt, the sweep CSV)."""

import re

from rigcal.formats.errors import FormatError

MAX_ABS_VALUE = 1e9  # µm (1 km) or px: far beyond any rig, so a typo or an overflow attempt is refused
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def decode_text(*, data: bytes, file: str) -> str:
    """Decode UTF-8 text (a BOM is allowed), naming the line of the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise FormatError(f"{file} line {line} is not UTF-8 text", file=file, line=line) from None


def parse_number(*, text: str, file: str, line: int, field: str) -> float:
    """Parse a finite decimal number within ±MAX_ABS_VALUE from a text cell."""
    if not _NUMBER.fullmatch(text) or not abs(value := float(text)) <= MAX_ABS_VALUE:
        raise FormatError(f"{file} line {line}: {field} must be a finite number within ±{MAX_ABS_VALUE:g}, "
                          f"got {text!r}", file=file, line=line, field=field)
    return value
