"""Capture bundles (docs/capture-bundle.md): parse a ZIP or a folder into a ParsedBundle (bundle_export writes one).

A bundle is capture.json + manifest.csv + the frames, or a Fiji TileConfiguration.txt + its tiles. Parsing
is pure (nothing is stored) and validates everything before it returns; each error names file, line, field.
"""

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from functools import partial
from pathlib import Path
from typing import BinaryIO

import numpy as np

from rigcal.formats.bundle_files import (
    DEFAULT_LIMITS,
    BundleFiles,
    BundleLimits,
    BundleTooLargeError,
    decode_gray,
    open_folder,
    open_zip,
    read_frame_header,
)
from rigcal.formats.bundle_meta import (
    CAPTURE_FILE,
    FORMAT,
    MANIFEST_FILE,
    ManifestRow,
    parse_capture_json,
    parse_manifest,
)
from rigcal.formats.errors import FormatError
from rigcal.formats.fiji import FIJI_FILES, find_tile_configuration, parse_tile_configuration
from rigcal.formats.image_headers import ImageHeader
from rigcal.formats.text_cells import MAX_ABS_VALUE

__all__ = ["DEFAULT_LIMITS", "FIJI_FILES", "FORMAT", "FRAME_ENTRY_FIELDS", "BundleLimits", "BundleTooLargeError",
           "FrameEntry", "ParsedBundle", "ParsedFrame", "parse_bundle_files", "parse_bundle_folder", "parse_bundle_zip"]


@dataclass(frozen=True, eq=False)
class FrameEntry:
    """A frame as a bundle lists it: its file, stage positions (µm), image size (px) and bit depth.

    A parsed frame adds its image, a stored one (api/schemas: CaptureFrameRead) the hash it is stored under."""

    index: int
    file_name: str
    x_um: float
    y_um: float
    z_um: float | None
    x_meas_um: float | None
    y_meas_um: float | None
    width_px: int
    height_px: int
    bit_depth: int

    def to_record(self, *, sha256: str) -> dict:
        """Return the entry as the values of a stored frame whose image is stored under sha256."""
        return {"sha256": sha256, **{name: getattr(self, name) for name in FRAME_ENTRY_FIELDS}}


FRAME_ENTRY_FIELDS = tuple(f.name for f in fields(FrameEntry))


@dataclass(frozen=True, eq=False)
class ParsedFrame(FrameEntry):
    """One frame of a bundle: its entry and its image, decoded on demand (grayscale, read-only).

    Small bundles keep their decoded images; larger ones are decoded again from the bundle on each access, so
    that a bundle never holds more than `keep_decoded_bytes` of pixels (docs/capture-bundle.md)."""

    load: Callable[[], np.ndarray] = field(repr=False)
    kept: np.ndarray | None = field(default=None, repr=False)

    @property
    def image(self) -> np.ndarray:
        """The decoded frame (uint8 or uint16, read-only)."""
        return self.kept if self.kept is not None else self.load()


@dataclass(frozen=True)
class ParsedBundle:
    """A fully validated bundle: meta (capture.json with defaults and derived keys) and its frames in order."""

    meta: dict
    frames: tuple[ParsedFrame, ...]
    layout: str  # "rigcal" (capture.json + manifest.csv) or "fiji" (TileConfiguration.txt)
    positions_file: str = MANIFEST_FILE  # the file the positions were read from

    @property
    def positions_kind(self) -> str:
        """"stage" (commanded stage positions) or "tile" (Fiji tile positions: content moves the other way)."""
        return "tile" if self.layout == "fiji" or self.meta.get("positions_kind") == "tile" else "stage"


def parse_bundle_zip(*, data: bytes | BinaryIO, filename: str = "bundle.zip", nominal_um_per_px: float | None = None,
                     limits: BundleLimits = DEFAULT_LIMITS) -> ParsedBundle:
    """Parse and validate a bundle uploaded as a ZIP (bytes, or a seekable file such as the spooled upload)."""
    files = open_zip(data=data, filename=filename, limits=limits)
    return parse_bundle_files(files=files, nominal_um_per_px=nominal_um_per_px)


def parse_bundle_folder(*, path: Path, nominal_um_per_px: float | None = None,
                        limits: BundleLimits = DEFAULT_LIMITS) -> ParsedBundle:
    """Parse and validate a bundle laid out in a folder."""
    return parse_bundle_files(files=open_folder(path=path, limits=limits), nominal_um_per_px=nominal_um_per_px)


def parse_bundle_files(*, files: BundleFiles, nominal_um_per_px: float | None) -> ParsedBundle:
    """Parse the files of a bundle: a RigCal layout if it has a manifest.csv, else a Fiji tile configuration."""
    limits = files.limits
    tiles = find_tile_configuration(names=files.names)
    if MANIFEST_FILE in files.names or tiles is None:
        layout, rows_file = "rigcal", MANIFEST_FILE
        if CAPTURE_FILE not in files.names:
            raise FormatError("the bundle has no capture.json (a bundle holds capture.json, manifest.csv and "
                              "the frames, or a Fiji TileConfiguration.txt and its tiles)", file=CAPTURE_FILE)
        meta = parse_capture_json(data=_read_text(files, CAPTURE_FILE), max_frame_pixels=limits.max_frame_pixels)
        meta = _merge_nominal(meta=meta, nominal_um_per_px=nominal_um_per_px, required_by=None)
        if MANIFEST_FILE not in files.names:
            raise FormatError("the bundle has no manifest.csv (header index,file,x_um,y_um)", file=MANIFEST_FILE)
        rows = parse_manifest(data=_read_text(files, MANIFEST_FILE), max_rows=limits.max_files)
    else:
        layout, rows_file = "fiji", tiles
        data = _read_text(files, CAPTURE_FILE) if CAPTURE_FILE in files.names else b"{}"
        meta = parse_capture_json(data=data, strict=False, max_frame_pixels=limits.max_frame_pixels)
        meta = _merge_nominal(meta=meta, nominal_um_per_px=nominal_um_per_px, required_by=tiles)
        rows = parse_tile_configuration(data=_read_text(files, tiles), file=tiles,
                                        um_per_px=meta["nominal_um_per_px"], max_rows=limits.max_files)
    frames = _read_frames(files=files, rows=rows, rows_file=rows_file, meta=meta)
    return ParsedBundle(meta=_complete_meta(meta=meta, frames=frames), frames=tuple(frames), layout=layout,
                        positions_file=rows_file)


def _read_text(files: BundleFiles, name: str) -> bytes:
    return files.read(name=name, max_bytes=files.limits.max_text_bytes)


def _merge_nominal(*, meta: dict, nominal_um_per_px: float | None, required_by: str | None) -> dict:
    """Fill nominal_um_per_px from the form field; it must agree with capture.json, and a Fiji bundle needs it."""
    if nominal_um_per_px is not None:
        value = nominal_um_per_px
        if type(value) not in (int, float) or not math.isfinite(value) or value <= 0:
            raise FormatError(f"nominal_um_per_px must be a positive number of µm per pixel, got {value!r}",
                              field="nominal_um_per_px")
        declared = meta["nominal_um_per_px"]
        if declared is not None and not math.isclose(declared, value, rel_tol=1e-9):
            raise FormatError(f"the form field nominal_um_per_px={value} disagrees with capture.json's "
                              f"{declared}", file=CAPTURE_FILE, field="nominal_um_per_px")
        meta["nominal_um_per_px"] = float(value)
    if required_by and meta["nominal_um_per_px"] is None:
        raise FormatError(f"{required_by} gives tile positions in pixels: send the form field "
                          f"nominal_um_per_px (µm per pixel) to convert them to µm", file=required_by,
                          field="nominal_um_per_px")
    return meta


def _check_names(*, files: BundleFiles, rows: list[ManifestRow], rows_file: str) -> None:
    seen: dict[str, int] = {}
    for row in rows:
        if row.file in seen:
            raise FormatError(f"{rows_file} line {row.line}: {row.file} is already listed on line "
                              f"{seen[row.file]}", file=rows_file, line=row.line, field="file")
        far = next((c for c in ("x_um", "y_um") if not abs(getattr(row, c)) <= MAX_ABS_VALUE), None)
        if far:
            raise FormatError(f"{rows_file} line {row.line}: {far} = {getattr(row, far):g} µm is beyond "
                              f"±{MAX_ABS_VALUE:g} µm", file=rows_file, line=row.line, field=far)
        if row.file not in files.names:
            raise FormatError(f"{rows_file} line {row.line}: {row.file} is not in the bundle",
                              file=rows_file, line=row.line, field="file")
        seen[row.file] = row.line


def _read_headers(*, files: BundleFiles, rows: list[ManifestRow], rows_file: str, meta: dict) -> list[ImageHeader]:
    """Every frame's header, checked for size, bit depth and the capture's pixel budget before any decoding."""
    limits = files.limits
    ref_w, ref_h = meta.get("image_width"), meta.get("image_height")
    reference = CAPTURE_FILE if (ref_w or ref_h) else None
    headers: list[ImageHeader] = []
    for row in rows:
        header = read_frame_header(files=files, name=row.file)
        width, height = header.width_px, header.height_px
        if reference is None:
            ref_w, ref_h, reference = width, height, row.file
        ref_w, ref_h = ref_w or width, ref_h or height
        if (width, height) != (ref_w, ref_h):
            field = "image_width" if width != ref_w else "image_height"
            against = (f"capture.json gives image_width={ref_w}, image_height={ref_h}" if reference == CAPTURE_FILE
                       else f"the first frame {reference} is {ref_w}×{ref_h} px; all frames have one size")
            raise FormatError(f"{row.file} is {width}×{height} px, but {against}", file=row.file, field=field)
        if headers and header.bit_depth != headers[0].bit_depth:
            raise FormatError(f"{row.file} is {header.bit_depth}-bit but {rows[0].file} is "
                              f"{headers[0].bit_depth}-bit; all frames of a capture have one bit depth",
                              file=row.file, field="bit_depth")
        headers.append(header)
    total = sum(h.pixels for h in headers)
    if total > limits.max_capture_pixels:
        raise BundleTooLargeError(f"the {len(rows)} frames hold {total} pixels; the limit is "
                                  f"{limits.max_capture_pixels} pixels per capture", file=rows_file)
    return headers


def _decode_frame(*, files: BundleFiles, name: str, header: ImageHeader) -> np.ndarray:
    image = decode_gray(data=files.read(name=name), file=name)
    if image.shape != (header.height_px, header.width_px) or image.itemsize * 8 != header.bit_depth:
        raise FormatError(f"{name} decodes to {image.shape[1]}×{image.shape[0]} px at {image.itemsize * 8} bit, "
                          f"but its header says {header.width_px}×{header.height_px} at {header.bit_depth} bit",
                          file=name)
    image.flags.writeable = False
    return image


def _read_frames(*, files: BundleFiles, rows: list[ManifestRow], rows_file: str, meta: dict) -> list[ParsedFrame]:
    """Check every name and header first, then decode each frame once (one at a time) to prove it decodes."""
    _check_names(files=files, rows=rows, rows_file=rows_file)
    headers = _read_headers(files=files, rows=rows, rows_file=rows_file, meta=meta)
    frames: list[ParsedFrame] = []
    kept_bytes = 0
    for row, header in zip(rows, headers):
        image = _decode_frame(files=files, name=row.file, header=header)
        kept_bytes += image.nbytes
        keep = kept_bytes <= files.limits.keep_decoded_bytes
        frames.append(ParsedFrame(
            index=row.index, file_name=row.file, x_um=row.x_um, y_um=row.y_um, z_um=row.z_um,
            x_meas_um=row.x_meas_um, y_meas_um=row.y_meas_um, width_px=header.width_px, height_px=header.height_px,
            bit_depth=header.bit_depth, kept=image if keep else None,
            load=partial(_decode_frame, files=files, name=row.file, header=header)))
        del image
    return frames


def _typical_step_um(values: list[float]) -> float | None:
    """The median non-zero move between consecutive frames along one axis (None if it never moves)."""
    steps = [abs(b - a) for a, b in itertools.pairwise(values) if abs(b - a) > 1e-9]
    return round(float(np.median(steps)), 6) if steps else None


def _complete_meta(*, meta: dict, frames: list[ParsedFrame]) -> dict:
    height, width = frames[0].height_px, frames[0].width_px
    meta = {**meta, "image_width": meta.get("image_width") or width, "image_height": meta.get("image_height") or height}
    meta["manifest_step_x_um"] = _typical_step_um([frame.x_um for frame in frames])
    meta["manifest_step_y_um"] = _typical_step_um([frame.y_um for frame in frames])
    return meta
