"""capture.json and manifest.csv of a capture bundle, validated; every error names file, line and field."""

import csv
import io
import json
import math
import re
from typing import Any, NamedTuple

from rigcal.formats.bundle_files import BundleTooLargeError, check_relative_path
from rigcal.formats.errors import FormatError
from rigcal.formats.limits import MAX_JSON_DEPTH, json_depth
from rigcal.formats.text_cells import MAX_ABS_VALUE, decode_text, parse_number

FORMAT = "rigcal.capture/1"
KINDS = ("grid",)
CAPTURE_FILE = "capture.json"
MANIFEST_FILE = "manifest.csv"
REQUIRED_COLUMNS = ("index", "file", "x_um", "y_um")
OPTIONAL_COLUMNS = ("z_um", "x_meas_um", "y_meas_um")
REQUIRED_KEYS = ("kind", "ruler_pitch_um", "image_width", "image_height", "step_x_um", "step_y_um",
                 "nominal_um_per_px")
NULLABLE_NUMBERS = ("ruler_pitch_um", "step_x_um", "step_y_um", "nominal_um_per_px", "camera_pixel_um",
                    "objective_magnification")
INTEGER_KEYS = ("image_width", "image_height")
RESERVED_KEYS = ("import", "manifest_step_x_um", "manifest_step_y_um")


class ManifestRow(NamedTuple):
    """One frame as a manifest (or a Fiji tile list) names it; positions in µm."""

    line: int
    index: int  # type: ignore[assignment]  # the manifest's column name, shadowing tuple.index
    file: str
    x_um: float
    y_um: float
    z_um: float | None = None
    x_meas_um: float | None = None
    y_meas_um: float | None = None


class _DuplicateKey(Exception):
    pass


def _line_of_key(text: str, key: str) -> int | None:
    match = re.search(r'"' + re.escape(key) + r'"\s*:', text)
    return None if match is None else text.count("\n", 0, match.start()) + 1


def _object_hook(pairs: list) -> dict:
    keys = [key for key, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise _DuplicateKey(key)
    return dict(pairs)


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number in JSON")


def _parse_finite_float(text: str) -> float:
    if not math.isfinite(value := float(text)):
        raise ValueError(f"{text} is out of range")
    return value


def _load_json(*, text: str) -> dict:
    if (depth := json_depth(text.encode())) > MAX_JSON_DEPTH:
        raise FormatError(f"capture.json nests {depth} levels deep; the limit is {MAX_JSON_DEPTH}",
                          file=CAPTURE_FILE)
    try:
        raw = json.loads(text, object_pairs_hook=_object_hook, parse_constant=_refuse_constant,
                         parse_float=_parse_finite_float)
    except _DuplicateKey as exc:
        key = exc.args[0]
        raise FormatError(f"capture.json gives {key!r} twice", file=CAPTURE_FILE, field=key,
                          line=_line_of_key(text, key)) from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"capture.json is not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})",
                          file=CAPTURE_FILE, line=exc.lineno) from None
    except ValueError as exc:
        raise FormatError(f"capture.json is not valid JSON: {exc}", file=CAPTURE_FILE) from None
    if not isinstance(raw, dict):
        raise FormatError("capture.json must hold one JSON object", file=CAPTURE_FILE, line=1)
    return raw


def parse_capture_json(*, data: bytes, strict: bool = True, max_frame_pixels: int | None = None) -> dict:
    """Validate capture.json and return its keys with defaults; strict=False makes every key optional."""
    text = decode_text(data=data, file=CAPTURE_FILE)
    meta = _load_json(text=text)

    def fail(key: str, message: str) -> FormatError:
        return FormatError(f"capture.json: {key} {message}", file=CAPTURE_FILE, line=_line_of_key(text, key),
                           field=key)

    for key in RESERVED_KEYS:
        if key in meta:
            raise fail(key, "is reserved (the server sets it); remove it")
    fmt = meta.setdefault("format", FORMAT)
    if fmt != FORMAT:
        raise fail("format", f"is {fmt!r}; this server reads {FORMAT!r}")
    for key in REQUIRED_KEYS if strict else ():
        if key not in meta:
            nullable = " (or null if unknown)" if key in NULLABLE_NUMBERS else ""
            raise FormatError(f"capture.json has no {key}; give it{nullable}", file=CAPTURE_FILE, field=key)
    if "kind" in meta and meta["kind"] not in KINDS:
        raise fail("kind", f"is {meta['kind']!r}; known kinds: {', '.join(KINDS)}")
    meta.setdefault("kind", "grid")
    for key in INTEGER_KEYS:
        value = meta.get(key)
        if key in meta and (type(value) is not int or value <= 0):
            raise fail(key, f"must be a positive integer (pixels), got {json.dumps(value)}")
    for key in NULLABLE_NUMBERS:
        value = meta.setdefault(key, None)
        if value is not None and (type(value) not in (int, float) or not 0 < value <= MAX_ABS_VALUE):
            raise fail(key, f"must be a positive number up to {MAX_ABS_VALUE:g} or null, got {json.dumps(value)}")
        meta[key] = None if value is None else float(value)
    if (max_frame_pixels and meta.get("image_width") and meta.get("image_height")
            and meta["image_width"] * meta["image_height"] > max_frame_pixels):
        raise BundleTooLargeError(f"capture.json: image_width × image_height exceeds {max_frame_pixels} pixels",
                                  file=CAPTURE_FILE, line=_line_of_key(text, "image_width"), field="image_width")
    meta["start_dir"] = _check_start_dir(value=meta.get("start_dir"), fail=fail)
    return meta


def _check_start_dir(*, value, fail) -> dict | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise fail("start_dir", f'must be an object like {{"x": 1, "y": -1}} or null, got {json.dumps(value)}')
    for axis, sign in value.items():
        if axis not in ("x", "y", "z"):
            raise fail("start_dir", f"names an unknown axis {axis!r} (x, y, z)")
        if type(sign) is not int or sign not in (-1, 0, 1):
            raise fail("start_dir", f"{axis} must be -1, 0 or 1 (0: unknown), got {json.dumps(sign)}")
    return value


def _check_header(*, columns: list[str]) -> None:
    def fail(message: str, field: str | None) -> FormatError:
        return FormatError(f"manifest.csv header: {message}", file=MANIFEST_FILE, line=1, field=field)

    for i, expected in enumerate(REQUIRED_COLUMNS):
        if i >= len(columns) or columns[i] != expected:
            got = ",".join(columns)
            raise fail(f"must start with {','.join(REQUIRED_COLUMNS)}, got {got!r}", expected)
    for i, column in enumerate(columns[len(REQUIRED_COLUMNS):], start=len(REQUIRED_COLUMNS)):
        if column not in OPTIONAL_COLUMNS:
            raise fail(f"unknown column {column!r} (optional columns: {', '.join(OPTIONAL_COLUMNS)})", column)
        if column in columns[:i]:
            raise fail(f"column {column!r} appears twice", column)
    if ("x_meas_um" in columns) != ("y_meas_um" in columns):
        missing = "y_meas_um" if "x_meas_um" in columns else "x_meas_um"
        raise fail("x_meas_um and y_meas_um come together", missing)


def _parse_row(*, values: dict[str, str], line: int, expected_index: int) -> ManifestRow:
    if not re.fullmatch(r"\d+", values["index"]):
        raise FormatError(f"manifest.csv line {line}: index must be an integer, got {values['index']!r}",
                          file=MANIFEST_FILE, line=line, field="index")
    if int(values["index"]) != expected_index:
        raise FormatError(f"manifest.csv line {line}: index is {values['index']}, expected {expected_index} "
                          f"(indices run 0, 1, 2, … in capture order)", file=MANIFEST_FILE, line=line,
                          field="index")
    file = check_relative_path(name=values["file"], what="file", file=MANIFEST_FILE, line=line, field="file")
    numbers: dict[str, Any] = {}  # float, or None for an empty optional column
    for column in ("x_um", "y_um", *OPTIONAL_COLUMNS):
        text = values.get(column, "")
        if not text and column in REQUIRED_COLUMNS:
            raise FormatError(f"manifest.csv line {line}: {column} is empty", file=MANIFEST_FILE, line=line,
                              field=column)
        numbers[column] = parse_number(text=text, file=MANIFEST_FILE, line=line, field=column) if text else None
    if (numbers["x_meas_um"] is None) != (numbers["y_meas_um"] is None):
        raise FormatError(f"manifest.csv line {line}: give both x_meas_um and y_meas_um or neither",
                          file=MANIFEST_FILE, line=line, field="x_meas_um")
    return ManifestRow(line=line, index=expected_index, file=file, **numbers)


def parse_manifest(*, data: bytes, max_rows: int) -> list[ManifestRow]:
    """Validate manifest.csv (header, one row per frame, index 0..N-1 in order) and return its rows."""
    reader = csv.reader(io.StringIO(decode_text(data=data, file=MANIFEST_FILE), newline=""))
    try:
        columns = [cell.strip() for cell in next(reader)]
        _check_header(columns=columns)
        rows: list[ManifestRow] = []
        for cells in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in cells):
                continue
            if len(cells) != len(columns):
                raise FormatError(f"manifest.csv line {line} has {len(cells)} cells; the header has "
                                  f"{len(columns)}", file=MANIFEST_FILE, line=line)
            values = dict(zip(columns, (cell.strip() for cell in cells)))
            rows.append(_parse_row(values=values, line=line, expected_index=len(rows)))
            if len(rows) > max_rows:
                raise BundleTooLargeError(f"manifest.csv lists more than {max_rows} frames", file=MANIFEST_FILE,
                                          line=line)
    except StopIteration:
        raise FormatError("manifest.csv is empty; its header is index,file,x_um,y_um", file=MANIFEST_FILE,
                          line=1) from None
    except csv.Error as exc:
        raise FormatError(f"manifest.csv line {reader.line_num}: {exc}", file=MANIFEST_FILE,
                          line=reader.line_num) from None
    if not rows:
        raise FormatError("manifest.csv lists no frames", file=MANIFEST_FILE, line=2)
    return rows
