"""The files of a bundle (formats/bundle_files.py): the ZIP or folder, its paths and size limits, and the
decoding of the frames; every refusal names the file it is about."""

import io
import struct
import zipfile

import numpy as np
import pytest

from rigcal.errors import ValidationError
from rigcal.formats.bundles import BundleLimits, parse_bundle_folder
from rigcal.formats.errors import BundleTooLargeError, FormatError
from tests.formats.helpers import H, W, rejection, where, with_json
from tests.helpers_bundles import encode_image, zip_bundle


@pytest.mark.parametrize("data", [b"", b"hello, not a zip", b"PK\x03\x04broken"])
def test_a_non_zip_upload_is_refused_naming_the_upload(data):
    error = rejection(data)
    assert where(error) == (FormatError, "upload.zip", None, "file") and "not a ZIP" in error.message


@pytest.mark.parametrize("entry", ["../x.png", "/etc/x", "frames/../../x.png", "C:/x.png", "frames\\x.png"])
def test_path_traversal_or_absolute_zip_entries_are_refused(files, entry):
    error = rejection({**files, entry: b"x"})
    assert where(error) == (FormatError, entry, None, None) and "relative path" in error.message


def test_a_duplicate_zip_entry_is_refused(files):
    buffer = io.BytesIO(zip_bundle(files))
    with pytest.warns(UserWarning), zipfile.ZipFile(buffer, "a") as archive:
        archive.writestr("frames/frame_000.png", b"again")
    assert where(rejection(buffer.getvalue())) == (FormatError, "frames/frame_000.png", None, None)


def test_an_encrypted_entry_is_refused(files):
    data = bytearray(zip_bundle(files))
    central = data.index(b"PK\x01\x02")
    data[central + 8] |= 0x1  # the central directory's "encrypted" flag of the first entry
    error = rejection(bytes(data))
    assert type(error) is FormatError and "encrypted" in error.message


def test_zip_bomb_guards_declared_size_and_file_count(files):
    data = bytearray(zip_bundle(files))
    central = data.index(b"PK\x01\x02")
    struct.pack_into("<I", data, central + 24, 3 << 30)  # claim 3 GiB uncompressed for capture.json
    error = rejection(bytes(data))
    assert where(error) == (BundleTooLargeError, "capture.json", None, None) and "the limit is 16777216 bytes" in error.message
    assert type(rejection(files, limits=BundleLimits(max_uncompressed_bytes=1000))) is BundleTooLargeError
    error = rejection(files, limits=BundleLimits(max_files=3))
    assert where(error) == (BundleTooLargeError, "upload.zip", None, "file")
    assert type(rejection(files, limits=BundleLimits(max_upload_bytes=100))) is BundleTooLargeError


def test_a_text_file_over_its_limit_is_refused(files):
    error = rejection(files, limits=BundleLimits(max_text_bytes=10))
    assert where(error) == (BundleTooLargeError, "capture.json", None, None)


def test_a_huge_image_header_is_refused_before_decoding(files):
    png = bytearray(files["frames/frame_002.png"])
    struct.pack_into(">II", png, 16, 100_000, 100_000)
    error = rejection({**files, "frames/frame_002.png": bytes(png)})
    assert where(error) == (BundleTooLargeError, "frames/frame_002.png", None, None)
    error = rejection(with_json(files, image_width=100_000, image_height=100_000))
    assert where(error) == (BundleTooLargeError, "capture.json", 5, "image_width")


@pytest.mark.parametrize("data, words", [
    (b"not an image at all", "not a PNG or TIFF"),
    (b"\xff\xd8\xff\xe0 jpeg", "not a PNG or TIFF"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "malformed header"),
    (b"II*\x00\x08\x00\x00\x00", "malformed header"),
])
def test_an_undecodable_frame_names_its_file(files, data, words):
    error = rejection({**files, "frames/frame_001.png": data})
    assert where(error) == (FormatError, "frames/frame_001.png", None, None) and words in error.message


def test_a_truncated_png_is_not_decodable(files):
    png = files["frames/frame_003.png"]
    error = rejection({**files, "frames/frame_003.png": png[: len(png) // 2]})
    assert where(error) == (FormatError, "frames/frame_003.png", None, None) and "not a decodable image" in error.message


def test_float_pixels_are_refused(files):
    tif = encode_image(np.zeros((H, W), np.float32), ext=".tif")
    error = rejection({**files, "frames/frame_000.png": tif})
    assert where(error) == (FormatError, "frames/frame_000.png", None, None) and "8- or 16-bit" in error.message


def test_a_folder_that_does_not_exist(tmp_path):
    with pytest.raises(ValidationError) as info:
        parse_bundle_folder(path=tmp_path / "nope")
    assert info.value.file == str(tmp_path / "nope")
