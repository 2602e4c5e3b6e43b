"""The files of a capture bundle, from a ZIP (bytes) or a folder: safe paths, size limits, image decoding."""

import io
import os
import re
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rigcal.errors import ValidationError

GIB = 1 << 30
MARKER_FILES = ("capture.json", "manifest.csv", "TileConfiguration.txt", "TileConfiguration.registered.txt")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TIFF_MAGICS = {b"II*\x00": ("<", False), b"MM\x00*": (">", False), b"II+\x00": ("<", True), b"MM\x00+": (">", True)}
_TIFF_INT_FORMATS = {3: "H", 4: "I", 16: "Q"}  # SHORT, LONG, LONG8
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError, ValueError, EOFError,
               OSError, zlib.error, struct.error)


@dataclass(frozen=True)
class BundleLimits:
    """Caps that keep a hostile upload (ZIP bomb, huge image header) from exhausting memory or disk."""

    max_upload_bytes: int = 2 * GIB
    max_uncompressed_bytes: int = 2 * GIB
    max_files: int = 10_000
    max_text_bytes: int = 16 << 20
    max_frame_pixels: int = 1 << 27
    max_decoded_bytes: int = 4 * GIB


DEFAULT_LIMITS = BundleLimits()


class BundleTooLargeError(ValidationError):
    """A bundle, or a file or image in it, exceeds a size limit."""

    status = 413
    code = "bundle_too_large"


def check_relative_path(*, name: str, what: str, file: str, line: int | None = None,
                        field: str | None = None) -> str:
    """Return a bundle-relative POSIX path; refuse absolute paths, '..', backslashes and drive letters."""
    if (not name or "\x00" in name or "\\" in name or name.startswith("/") or re.match(r"[A-Za-z]:", name)
            or ".." in name.split("/")):
        raise ValidationError(f"{what} {name!r} is not a relative path inside the bundle (absolute paths, "
                              f"'..', backslashes and drive letters are refused)", file=file, line=line, field=field)
    parts = [part for part in name.split("/") if part not in ("", ".")]
    if not parts:
        raise ValidationError(f"{what} {name!r} names no file", file=file, line=line, field=field)
    return "/".join(parts)


def _is_ignored(name: str) -> bool:
    return name.startswith("__MACOSX/") or name.rsplit("/", 1)[-1] == ".DS_Store"


def _strip_common_root(names: list[str]) -> str:
    """Return the one top folder holding the whole bundle (a zipped folder), or '' if the bundle is at the root."""
    if any(name in MARKER_FILES for name in names):
        return ""
    tops = {name.split("/", 1)[0] for name in names}
    if len(tops) == 1 and all("/" in name for name in names):
        return tops.pop() + "/"
    return ""


class BundleFiles:
    """The files of a bundle by relative path; reads are bounded by the limits."""

    def __init__(self, *, label: str, sizes: dict[str, int], reader, limits: BundleLimits) -> None:
        if sum(sizes.values()) > limits.max_uncompressed_bytes:
            raise BundleTooLargeError(f"{label} unpacks to {sum(sizes.values())} bytes; the limit is "
                                      f"{limits.max_uncompressed_bytes}", file=label)
        prefix = _strip_common_root(list(sizes))
        self.label = label
        self.limits = limits
        self._sizes = {name[len(prefix):]: size for name, size in sizes.items()}
        self._paths = {name[len(prefix):]: name for name in sizes}
        self._reader = reader

    @property
    def names(self) -> frozenset[str]:
        """The relative paths of every file in the bundle."""
        return frozenset(self._sizes)

    def read(self, *, name: str, max_bytes: int | None = None) -> bytes:
        """Return a file's bytes, refusing more than its declared size (or max_bytes)."""
        cap = self._sizes[name] if max_bytes is None else max_bytes
        if self._sizes[name] > cap:
            raise BundleTooLargeError(f"{name} is {self._sizes[name]} bytes; the limit is {cap}", file=name)
        try:
            data = self._reader(self._paths[name], self._sizes[name] + 1)
        except _ZIP_ERRORS as exc:
            raise ValidationError(f"{name} cannot be read from {self.label}: {exc}", file=name) from None
        if len(data) > self._sizes[name]:
            raise BundleTooLargeError(f"{name} unpacks to more than its declared {self._sizes[name]} bytes",
                                      file=name)
        return data


def open_zip(*, data: bytes, filename: str, limits: BundleLimits = DEFAULT_LIMITS) -> BundleFiles:
    """Open a ZIP upload, checking every entry's path, the file count and the declared total size."""
    if len(data) > limits.max_upload_bytes:
        raise BundleTooLargeError(f"{filename} is {len(data)} bytes; the limit is {limits.max_upload_bytes}",
                                  file=filename, field="file")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        infos = archive.infolist()
    except _ZIP_ERRORS:
        raise ValidationError(f"{filename} is not a ZIP archive; a capture bundle is a ZIP of capture.json, "
                              f"manifest.csv and the frames", file=filename, field="file") from None
    if len(infos) > limits.max_files:
        raise BundleTooLargeError(f"{filename} holds {len(infos)} entries; the limit is {limits.max_files}",
                                  file=filename, field="file")
    sizes: dict[str, int] = {}
    raw_names: dict[str, str] = {}
    for info in infos:
        name = check_relative_path(name=info.filename, what="ZIP entry", file=info.filename)
        if info.is_dir() or _is_ignored(name):
            continue
        if info.flag_bits & 0x1:
            raise ValidationError(f"ZIP entry {info.filename!r} is encrypted", file=info.filename)
        if name in sizes:
            raise ValidationError(f"ZIP entry {name!r} appears twice", file=info.filename)
        sizes[name], raw_names[name] = info.file_size, info.filename

    def read(name: str, max_bytes: int) -> bytes:
        with archive.open(raw_names[name]) as fh:
            return fh.read(max_bytes)

    return BundleFiles(label=filename, sizes=sizes, reader=read, limits=limits)


def open_folder(*, path: Path, limits: BundleLimits = DEFAULT_LIMITS) -> BundleFiles:
    """Open a bundle folder (the CLI's input), with the same limits as a ZIP."""
    root = Path(path)
    if not root.is_dir():
        raise ValidationError(f"{root} is not a folder", file=str(root))
    sizes: dict[str, int] = {}
    for folder, _dirs, files in os.walk(root):
        for file in files:
            name = (Path(folder) / file).relative_to(root).as_posix()
            if _is_ignored(name):
                continue
            sizes[check_relative_path(name=name, what="file", file=name)] = (Path(folder) / file).stat().st_size
            if len(sizes) > limits.max_files:
                raise BundleTooLargeError(f"{root} holds more than {limits.max_files} files", file=str(root))

    def read(name: str, max_bytes: int) -> bytes:
        with open(root / name, "rb") as fh:
            return fh.read(max_bytes)

    return BundleFiles(label=str(root), sizes=sizes, reader=read, limits=limits)


def read_image_size_px(*, data: bytes, file: str) -> tuple[int, int]:
    """Return (width, height) from a PNG or TIFF header, without decoding the pixels."""
    try:
        if data.startswith(PNG_MAGIC):
            if data[12:16] != b"IHDR":
                raise struct.error("IHDR is not the first chunk")
            return struct.unpack_from(">II", data, 16)
        if data[:4] in TIFF_MAGICS:
            return _read_tiff_size_px(data=data)
    except struct.error as exc:
        raise ValidationError(f"{file} is not a decodable image: malformed header ({exc})", file=file) from None
    raise ValidationError(f"{file} is not a PNG or TIFF image", file=file)


def _read_tiff_size_px(*, data: bytes) -> tuple[int, int]:
    endian, big = TIFF_MAGICS[data[:4]]
    if big:
        (offset,) = struct.unpack_from(endian + "Q", data, 8)
        (count,) = struct.unpack_from(endian + "Q", data, offset)
        entry, first, step = endian + "HHQ8s", offset + 8, 20
    else:
        (offset,) = struct.unpack_from(endian + "I", data, 4)
        (count,) = struct.unpack_from(endian + "H", data, offset)
        entry, first, step = endian + "HHI4s", offset + 2, 12
    found: dict[int, int] = {}
    for i in range(min(count, 4096)):
        tag, kind, _n, value = struct.unpack_from(entry, data, first + i * step)
        if tag in (256, 257) and kind in _TIFF_INT_FORMATS:
            found[tag] = struct.unpack_from(endian + _TIFF_INT_FORMATS[kind], value)[0]
    if len(found) != 2:
        raise struct.error("no ImageWidth and ImageLength tags")
    return found[256], found[257]


def decode_gray(*, data: bytes, file: str) -> np.ndarray:
    """Decode a PNG or TIFF as an 8- or 16-bit grayscale array (colour is converted to grayscale)."""
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValidationError(f"{file} is not a decodable image", file=file)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValidationError(f"{file} has {image.dtype} pixels; frames must be 8- or 16-bit", file=file)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    elif image.ndim == 3:
        image = image[:, :, 0]
    if image.ndim != 2:
        raise ValidationError(f"{file} is a {image.ndim}-D image; frames are 2-D", file=file)
    return np.ascontiguousarray(image)
