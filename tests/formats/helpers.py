"""Parsing a spoiled bundle in the format tests: the error a bundle is refused with, and where it points.

A refusal is checked by its class (the formats' error tree: `FormatError`, or `BundleTooLargeError` for a
size limit) and by the file, line and field it names; which HTTP status each class becomes is the api
layer's table, tested in tests/api/test_errors.py."""

import json

import pytest

from rigcal.errors import ValidationError
from rigcal.formats.bundles import parse_bundle_zip
from tests.helpers_bundles import zip_bundle

W, H = 80, 60  # the frames of the `grid` fixture (tests/formats/conftest.py), px


def parse(files_or_zip, **kwargs):
    """Parse a dict of files (zipped here) or a ZIP's bytes, uploaded as upload.zip."""
    data = files_or_zip if isinstance(files_or_zip, bytes) else zip_bundle(files_or_zip)
    return parse_bundle_zip(data=data, filename="upload.zip", **kwargs)


def rejection(files_or_zip, **kwargs) -> ValidationError:
    """The error a bundle is refused with (the test fails if it parses)."""
    with pytest.raises(ValidationError) as info:
        parse(files_or_zip, **kwargs)
    return info.value


def where(error: ValidationError) -> tuple:
    """The error's class and the place it names: (class, file, line, field)."""
    return type(error), error.file, error.line, error.field


def positions(frame) -> tuple:
    return frame.x_um, frame.y_um, frame.z_um, frame.x_meas_um, frame.y_meas_um


def with_json(files, **changes):
    """The files with capture.json's keys changed (written indented: one key a line)."""
    meta = json.loads(files["capture.json"])
    meta.update(changes)
    return {**files, "capture.json": json.dumps(meta, indent=2).encode()}


def with_manifest(files, text: str):
    return {**files, "manifest.csv": text.encode()}
