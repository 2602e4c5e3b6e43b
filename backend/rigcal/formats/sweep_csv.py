"""The laser sweep CSV (docs/sweep-csv.md), parsed and validated; every error names file, line and field.

Header `axis,x_um,y_um,z_um,u_um,v_um,w_um`, in that order. Tolerated: a UTF-8 BOM, CRLF line ends,
spaces around cells, trailing empty cells and blank lines. Everything else (another header, an axis other
than X, Y, Z, a cell that is not a finite decimal number, a missing or extra cell) is refused;
docs/sweep-csv.md has the details.
"""

import csv
import io
from dataclasses import dataclass

from rigcal.formats.errors import FormatError, SweepTooLargeError
from rigcal.formats.text_cells import decode_text, parse_number

COLUMNS = ("axis", "x_um", "y_um", "z_um", "u_um", "v_um", "w_um")
AXES = ("X", "Y", "Z")
MIN_POINTS_PER_AXIS = 3  # a line fit with a residual needs three points
MAX_SWEEP_BYTES = 16 << 20
MAX_SWEEP_ROWS = 100_000


@dataclass(frozen=True, slots=True)
class SweepReading:
    """One reading: the axis that moved, the encoder position x/y/z and the sensor readings u/v/w (µm).

    A CSV row, a reading taken on a rig and a stored sweep point (api/schemas: SweepPointRead) are all one."""

    axis: str
    x_um: float
    y_um: float
    z_um: float
    u_um: float
    v_um: float
    w_um: float

    def to_record(self, *, index: int) -> dict:
        """Return the reading as the values of a stored sweep point."""
        return {"index": index, **{name: getattr(self, name) for name in COLUMNS}}


@dataclass(frozen=True, slots=True)
class SweepRow(SweepReading):
    """A reading as the CSV gives it, with the line it stands on."""

    line: int


def _check_header(*, cells: list[str], file: str, line: int) -> None:
    names = [cell.strip() for cell in cells]
    for position, expected in enumerate(COLUMNS):
        got = names[position] if position < len(names) else None
        if got != expected:
            found = "nothing" if got is None else repr(got)
            raise FormatError(f"{file} line {line}: column {position + 1} of the header must be {expected!r}, "
                              f"found {found} (header: {','.join(COLUMNS)})", file=file, line=line,
                              field=expected)
    if len(names) > len(COLUMNS):
        raise FormatError(f"{file} line {line}: unexpected header column {names[len(COLUMNS)]!r} "
                          f"(header: {','.join(COLUMNS)})", file=file, line=line, field=names[len(COLUMNS)])


def _parse_row(*, cells: list[str], file: str, line: int) -> SweepRow:
    cells = [cell.strip() for cell in cells]
    while len(cells) > len(COLUMNS) and not cells[-1]:
        cells.pop()  # trailing commas, as spreadsheets write them
    if len(cells) < len(COLUMNS):
        missing = COLUMNS[len(cells)]
        raise FormatError(f"{file} line {line}: {len(cells)} cells where the header has {len(COLUMNS)}; "
                          f"{missing} is missing", file=file, line=line, field=missing)
    if len(cells) > len(COLUMNS):
        raise FormatError(f"{file} line {line}: {len(cells)} cells where the header has {len(COLUMNS)}: "
                          f"unexpected {cells[len(COLUMNS)]!r} after w_um", file=file, line=line)
    if cells[0] not in AXES:
        raise FormatError(f"{file} line {line}: axis must be X, Y or Z, got {cells[0]!r}", file=file,
                          line=line, field="axis")
    values = {name: parse_number(text=text, file=file, line=line, field=name)
              for name, text in zip(COLUMNS[1:], cells[1:])}
    return SweepRow(axis=cells[0], **values, line=line)


def _check_axes(*, rows: list[SweepRow], file: str) -> None:
    for axis in AXES:
        count = sum(row.axis == axis for row in rows)
        if count < MIN_POINTS_PER_AXIS:
            raise FormatError(f"{file}: axis {axis} has {count} point(s); each of X, Y and Z needs at least "
                              f"{MIN_POINTS_PER_AXIS}", file=file, field="axis")


def parse_sweep_csv(*, data: bytes, file: str, max_rows: int = MAX_SWEEP_ROWS) -> list[SweepRow]:
    """Parse and validate a whole laser sweep CSV; return its rows in file order."""
    if len(data) > MAX_SWEEP_BYTES:
        raise SweepTooLargeError(f"{file} is {len(data)} bytes; the limit is {MAX_SWEEP_BYTES}", file=file,
                                 field="file")
    text = decode_text(data=data, file=file)
    if "\x00" in text:
        line = text[:text.index("\x00")].count("\n") + 1
        raise FormatError(f"{file} line {line} holds a NUL byte; is it a CSV file?", file=file, line=line)
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    header_seen = False
    rows: list = []
    try:
        for cells in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in cells):
                continue  # a blank line (or one of bare commas) carries nothing
            if not header_seen:
                _check_header(cells=cells, file=file, line=line)
                header_seen = True
                continue
            if len(rows) >= max_rows:
                raise SweepTooLargeError(f"{file} has more than {max_rows} rows", file=file, line=line)
            rows.append(_parse_row(cells=cells, file=file, line=line))
    except csv.Error as exc:
        raise FormatError(f"{file} line {reader.line_num}: not valid CSV: {exc}", file=file,
                          line=reader.line_num) from None
    if not header_seen:
        raise FormatError(f"{file} is empty; expected the header {','.join(COLUMNS)}", file=file, line=1,
                          field="file")
    if not rows:
        raise FormatError(f"{file} has a header but no rows", file=file, field="file")
    _check_axes(rows=rows, file=file)
    return rows
