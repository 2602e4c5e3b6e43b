"""The files of a capture bundle, from a ZIP (bytes) or a folder: safe paths, size limits, image decoding."""

import io
import os
import re
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np

from rigcal.formats.errors import BundleTooLargeError, FormatError
from rigcal.formats.image_headers import ImageHeader, read_image_header

GIB = 1 << 30
MIB = 1 << 20
MARKER_FILES = ("capture.json", "manifest.csv", "TileConfiguration.txt", "TileConfiguration.registered.txt")
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError, ValueError, EOFError,
               OSError, zlib.error, struct.error)


@dataclass(frozen=True)
class BundleLimits:
    """Caps that keep a hostile upload (ZIP bomb, huge image header) from exhausting memory or disk.

    Every cap is checked before the bytes or pixels it guards are read or decoded (docs/capture-bundle.md)."""

    max_upload_bytes: int = 2 * GIB
    max_uncompressed_bytes: int = 4 * GIB
    max_member_bytes: int = 512 * MIB
    max_files: int = 10_000
    max_text_bytes: int = 16 * MIB
    max_frame_pixels: int = 1 << 26
    max_capture_pixels: int = 1 << 31
    keep_decoded_bytes: int = 256 * MIB


DEFAULT_LIMITS = BundleLimits()



def check_relative_path(*, name: str, what: str, file: str, line: int | None = None,
                        field: str | None = None) -> str:
    """Return a bundle-relative POSIX path; refuse absolute paths, '..', backslashes and drive letters."""
    if (not name or "\x00" in name or "\\" in name or name.startswith("/") or re.match(r"[A-Za-z]:", name)
            or ".." in name.split("/")):
        raise FormatError(f"{what} {name!r} is not a relative path inside the bundle (absolute paths, "
                          f"'..', backslashes and drive letters are refused)", file=file, line=line, field=field)
    parts = [part for part in name.split("/") if part not in ("", ".")]
    if not parts:
        raise FormatError(f"{what} {name!r} names no file", file=file, line=line, field=field)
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
    """The files of a bundle by relative path; every read is bounded by the member and total caps."""

    def __init__(self, *, label: str, sizes: dict[str, int], opener, limits: BundleLimits) -> None:
        if sum(sizes.values()) > limits.max_uncompressed_bytes:
            raise BundleTooLargeError(f"{label} unpacks to {sum(sizes.values())} bytes; the limit is "
                                      f"{limits.max_uncompressed_bytes} bytes", file=label)
        prefix = _strip_common_root(list(sizes))
        self.label = label
        self.limits = limits
        self._sizes = {name[len(prefix):]: size for name, size in sizes.items()}
        self._paths = {name[len(prefix):]: name for name in sizes}
        self._opener = opener

    @property
    def names(self) -> frozenset[str]:
        """The relative paths of every file in the bundle."""
        return frozenset(self._sizes)

    def size_bytes(self, *, name: str) -> int:
        """The size a file declares (a ZIP entry's uncompressed size)."""
        return self._sizes[name]

    def read(self, *, name: str, max_bytes: int | None = None) -> bytes:
        """Return a file's bytes, refusing (before reading) more than max_bytes or the per-member cap."""
        cap = min(self.limits.max_member_bytes, max_bytes or self.limits.max_member_bytes)
        if self._sizes[name] > cap:
            raise BundleTooLargeError(f"{name} is {self._sizes[name]} bytes; the limit is {cap} bytes", file=name)
        data = self.stream(name=name, action=lambda fh: fh.read(self._sizes[name] + 1))
        if len(data) > self._sizes[name]:
            raise BundleTooLargeError(f"{name} unpacks to more than its declared {self._sizes[name]} bytes",
                                      file=name)
        return data

    def stream(self, *, name: str, action):
        """Run action(stream) on an open, seekable stream of a file; read errors become a 422 naming it."""
        try:
            with self._opener(self._paths[name]) as fh:
                return action(fh)
        except _ZIP_ERRORS as exc:
            raise FormatError(f"{name} cannot be read from {self.label}: {exc}", file=name) from None


def _archive_size(fileobj: BinaryIO) -> int:
    fileobj.seek(0, io.SEEK_END)
    size = fileobj.tell()
    fileobj.seek(0)
    return size


def open_zip(*, data: bytes | BinaryIO, filename: str, limits: BundleLimits = DEFAULT_LIMITS) -> BundleFiles:
    """Open a ZIP (bytes or a seekable file), checking every entry's path, the count and the declared sizes."""
    fileobj = io.BytesIO(data) if isinstance(data, bytes | bytearray) else data
    size = _archive_size(fileobj)
    if size > limits.max_upload_bytes:
        raise BundleTooLargeError(f"{filename} is {size} bytes; the limit is {limits.max_upload_bytes} bytes",
                                  file=filename, field="file")
    try:
        archive = zipfile.ZipFile(fileobj)
        infos = archive.infolist()
    except _ZIP_ERRORS:
        raise FormatError(f"{filename} is not a ZIP archive; a capture bundle is a ZIP of capture.json, "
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
            raise FormatError(f"ZIP entry {info.filename!r} is encrypted", file=info.filename)
        if name in sizes:
            raise FormatError(f"ZIP entry {name!r} appears twice", file=info.filename)
        sizes[name], raw_names[name] = info.file_size, info.filename
    return BundleFiles(label=filename, sizes=sizes, opener=lambda name: archive.open(raw_names[name]),
                       limits=limits)


def open_folder(*, path: Path, limits: BundleLimits = DEFAULT_LIMITS) -> BundleFiles:
    """Open a bundle folder (the CLI's input), with the same limits as a ZIP."""
    root = Path(path)
    if not root.is_dir():
        raise FormatError(f"{root} is not a folder", file=str(root))
    sizes: dict[str, int] = {}
    for folder, _dirs, files in os.walk(root):
        for file in files:
            name = (Path(folder) / file).relative_to(root).as_posix()
            if _is_ignored(name):
                continue
            sizes[check_relative_path(name=name, what="file", file=name)] = (Path(folder) / file).stat().st_size
            if len(sizes) > limits.max_files:
                raise BundleTooLargeError(f"{root} holds more than {limits.max_files} files", file=str(root))
    return BundleFiles(label=str(root), sizes=sizes, opener=lambda name: open(root / name, "rb"), limits=limits)


def read_frame_header(*, files: BundleFiles, name: str) -> ImageHeader:
    """Read a frame's header from its first bytes (the member is never read whole for this)."""
    size = files.size_bytes(name=name)
    if size > files.limits.max_member_bytes:
        raise BundleTooLargeError(f"{name} is {size} bytes; the limit is {files.limits.max_member_bytes} bytes "
                                  f"per file", file=name)
    header = files.stream(name=name, action=lambda fh: read_image_header(stream=fh, size_bytes=size, file=name))
    if header.pixels > files.limits.max_frame_pixels:
        raise BundleTooLargeError(f"{name} is {header.width_px}×{header.height_px} px; the limit is "
                                  f"{files.limits.max_frame_pixels} pixels per frame", file=name)
    return header


def decode_gray(*, data: bytes, file: str) -> np.ndarray:
    """Decode a PNG or TIFF as an 8- or 16-bit grayscale array (colour is converted to grayscale)."""
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FormatError(f"{file} is not a decodable image", file=file)
    if image.dtype not in (np.uint8, np.uint16):
        raise FormatError(f"{file} has {image.dtype} pixels; frames must be 8- or 16-bit", file=file)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    elif image.ndim == 3:
        image = image[:, :, 0]
    if image.ndim != 2:
        raise FormatError(f"{file} is a {image.ndim}-D image; frames are 2-D", file=file)
    return np.ascontiguousarray(image)
