"""Hostile bundles are refused from their headers, before anything is decoded; the memory ceiling is asserted
from the process's own peak-RSS counter (docs/limits.md)."""

import io
import json
import struct
import zipfile
import zlib
from functools import lru_cache

import cv2
import numpy as np
import pytest

from rigcal.errors import ValidationError
from rigcal.formats.bundles import DEFAULT_LIMITS, BundleLimits, parse_bundle_zip
from rigcal.formats.errors import BundleTooLargeError, FormatError
from tests.helpers_bundles import bundle_files, encode_image, snap_virtual_grid, zip_bundle
from tests.memory import peak_rss

MIB = 1 << 20
CEILING_MIB = 120  # far below any of the decoded sizes below (2 GiB and more)


@lru_cache(maxsize=2)
def zero_png(side_px: int) -> bytes:
    """An all-zero grayscale PNG (a few hundred kB for 11585²: deflate packs zeros ~1000:1)."""
    ok, png = cv2.imencode(".png", np.zeros((side_px, side_px), np.uint8), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    assert ok
    return png.tobytes()


def manifest_for(names: list[str]) -> bytes:
    return ("index,file,x_um,y_um\n" + "".join(f"{i},{n},{i * 100.0},0\n" for i, n in enumerate(names))).encode()


def capture_json(side_px: int = 64) -> bytes:
    """capture.json of square frames (a lie where the frames are bigger: the frame headers are what count)."""
    meta = {"kind": "grid", "ruler_pitch_um": None, "image_width": side_px, "image_height": side_px,
            "step_x_um": None, "step_y_um": None, "nominal_um_per_px": 1.0}
    return json.dumps(meta).encode()


def frames_zip(png: bytes, count: int, *, side_px: int = 64) -> bytes:
    names = [f"f{i:02d}.png" for i in range(count)]
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as archive:
        archive.writestr("capture.json", capture_json(side_px))
        archive.writestr("manifest.csv", manifest_for(names))
        for name in names:
            archive.writestr(name, png)  # deflating a PNG of zeros again leaves a few kB
    return buffer.getvalue()


def refused(data: bytes, **kwargs) -> ValidationError:
    with pytest.raises(ValidationError) as info:
        parse_bundle_zip(data=data, filename="bomb.zip", **kwargs)
    return info.value


def test_sixteen_all_zero_11585_px_frames_are_refused_from_their_headers():
    data = frames_zip(zero_png(11585), 16)
    assert len(data) < 100_000, "a small upload that would decode to 16 × 134 Mpx"
    with peak_rss() as peak:
        error = refused(data)
    assert type(error) is BundleTooLargeError and error.file == "f00.png"
    assert f"{DEFAULT_LIMITS.max_frame_pixels} pixels per frame" in error.message
    assert peak.growth_mib < CEILING_MIB


def test_frames_within_the_frame_limit_but_over_the_capture_budget_are_refused_before_decoding():
    side = 8000  # 64 Mpx: one frame is allowed, 40 of them are 2.56 Gpx
    data = frames_zip(zero_png(side), 40, side_px=side)
    with peak_rss() as peak:
        error = refused(data)
    assert type(error) is BundleTooLargeError and error.file == "manifest.csv"
    assert f"the limit is {DEFAULT_LIMITS.max_capture_pixels} pixels per capture" in error.message
    assert peak.growth_mib < CEILING_MIB


def _member_bomb(*, header: bytes, zeros_bytes: int, declared: int | None = None) -> bytes:
    """A bundle whose frame is a valid header followed by zeros, streamed into the ZIP chunk by chunk."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        archive.writestr("capture.json", capture_json())
        archive.writestr("manifest.csv", manifest_for(["f00.png", "f01.png"]))
        archive.writestr("f01.png", zero_png(64))
        with archive.open("f00.png", "w") as member:
            member.write(header)
            chunk = bytes(8 * MIB)
            for _ in range(zeros_bytes // len(chunk)):
                member.write(chunk)
    data = bytearray(buffer.getvalue())
    if declared is not None:  # lie about the uncompressed size in f00.png's (the last) central directory entry
        central = data.rindex(b"PK\x01\x02")
        struct.pack_into("<I", data, central + 24, declared)
    return bytes(data)


def _png_header(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))


def test_a_member_is_never_read_whole_before_its_header_is_checked():
    # 400 MB of zeros (~0.4 MB compressed) behind a header claiming 9000 × 9000 px (81 Mpx, over the limit)
    data = _member_bomb(header=_png_header(9000, 9000), zeros_bytes=400 * MIB)
    assert len(data) < 4 * MIB
    with peak_rss() as peak:
        error = refused(data)
    assert type(error) is BundleTooLargeError and error.file == "f00.png" and "pixels per frame" in error.message
    assert peak.growth_mib < CEILING_MIB


def test_a_member_over_the_per_file_cap_is_refused_before_reading():
    data = _member_bomb(header=_png_header(64, 64), zeros_bytes=600 * MIB)
    with peak_rss() as peak:
        error = refused(data)
    assert type(error) is BundleTooLargeError and error.file == "f00.png"
    assert f"the limit is {DEFAULT_LIMITS.max_member_bytes} bytes per file" in error.message
    assert peak.growth_mib < CEILING_MIB


def test_a_member_that_unpacks_to_more_than_it_declares_is_cut_off():
    data = _member_bomb(header=_png_header(64, 64), zeros_bytes=200 * MIB, declared=4096)
    with peak_rss() as peak:
        error = refused(data)
    # zipfile stops at the declared size, and the entry's CRC then fails: a format error naming the entry
    assert type(error) is FormatError and error.file == "f00.png" and "Bad CRC-32" in error.message
    assert peak.growth_mib < CEILING_MIB


@pytest.fixture(scope="module")
def grid():
    return snap_virtual_grid(columns=2, rows=2, width_px=80, height_px=60)


def test_mixed_8_and_16_bit_frames_are_refused_naming_the_frame(grid):
    shots, meta = grid
    files = bundle_files(shots=shots, meta=meta)
    files["frames/frame_002.png"] = encode_image(shots[2].image.astype(np.uint16) * 257)
    error = refused(zip_bundle(files))
    assert (type(error), error.file, error.field) == (FormatError, "frames/frame_002.png", "bit_depth")
    assert "16-bit" in error.message and "frames/frame_000.png is 8-bit" in error.message


def test_a_large_bundle_keeps_no_decoded_frames_and_decodes_each_on_demand(grid):
    shots, meta = grid
    data = zip_bundle(bundle_files(shots=shots, meta=meta))
    bundle = parse_bundle_zip(data=data, limits=BundleLimits(keep_decoded_bytes=80 * 60 * 2))
    assert [f.kept is not None for f in bundle.frames] == [True, True, False, False]
    assert all(np.array_equal(f.image, shot.image) for f, shot in zip(bundle.frames, shots))
    assert bundle.frames[3].image is not bundle.frames[3].image, "decoded afresh, not held"


def test_tiff_headers_with_the_directory_after_the_pixels_are_read_by_seeking(grid):
    shots, meta = grid
    files = bundle_files(shots=shots, meta=meta, ext=".tif", convert=lambda im: im.astype(np.uint16) * 3)
    tif = files["frames/frame_000.tif"]
    assert struct.unpack_from("<I", tif, 4)[0] > 1000, "OpenCV writes the IFD after the strips"
    bundle = parse_bundle_zip(data=zip_bundle(files))
    assert all(f.bit_depth == 16 and (f.width_px, f.height_px) == (80, 60) for f in bundle.frames)
    assert cv2.imdecode(np.frombuffer(tif, np.uint8), cv2.IMREAD_UNCHANGED).dtype == np.uint16
