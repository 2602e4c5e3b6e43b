"""capture.json and manifest.csv (formats/bundle_meta.py), inside a bundle: every refusal names file, line
and field."""

import json

import pytest

from rigcal.formats.errors import FormatError
from tests.formats.helpers import rejection, where, with_json, with_manifest
from tests.helpers_bundles import manifest_csv

ROW0, ROW1 = "0,frames/frame_000.png,0,0", "1,frames/frame_001.png,40,0"


@pytest.mark.parametrize("text, line", [('{"kind": "grid",\n "image_width": 80,,}', 2), ("[1, 2]", 1),
                                        ('{"kind": "grid",\n"x": NaN}', None), ('{"a": 1e999}', None)])
def test_bad_json_names_the_line(files, text, line):
    error = rejection({**files, "capture.json": text.encode()})
    assert where(error) == (FormatError, "capture.json", line, None)


def test_a_duplicate_json_key_names_key_and_line(files):
    text = files["capture.json"].decode().replace('"kind": "grid",', '"kind": "grid",\n  "kind": "grid",')
    assert where(rejection({**files, "capture.json": text.encode()})) == (FormatError, "capture.json", 3, "kind")


def test_capture_json_that_is_not_utf8(files):
    data = files["capture.json"].replace(b'"test"', b'"t\xe9st"')
    assert where(rejection({**files, "capture.json": data})) == (FormatError, "capture.json", 10, None)


@pytest.mark.parametrize("key, value, line", [
    ("image_width", "80", 5), ("image_width", 80.5, 5), ("image_height", True, 6), ("image_height", 0, 6),
    ("ruler_pitch_um", -50, 4), ("step_x_um", 0, 7), ("step_y_um", "30", 8), ("nominal_um_per_px", [0.5], 9),
    ("kind", None, 3), ("kind", "spiral", 3), ("format", "rigcal.capture/2", 2), ("format", 1, 2),
    ("start_dir", "+x", 12), ("start_dir", {"x": 2}, 12), ("start_dir", {"w": 1}, 12),
    ("camera_pixel_um", 0, 12), ("objective_magnification", "20x", 12), ("import", {}, 12),
])
def test_wrong_types_non_positive_numbers_and_unknown_values_name_field_and_line(files, key, value, line):
    error = rejection(with_json(files, **{key: value}))
    assert where(error) == (FormatError, "capture.json", line, key), error.message


@pytest.mark.parametrize("key", ["kind", "image_width", "image_height", "ruler_pitch_um", "step_x_um",
                                 "step_y_um", "nominal_um_per_px"])
def test_a_missing_required_key_is_named(files, key):
    meta = json.loads(files["capture.json"])
    del meta[key]
    error = rejection({**files, "capture.json": json.dumps(meta).encode()})
    assert where(error) == (FormatError, "capture.json", None, key)


@pytest.mark.parametrize("text, line, field", [
    ("", 1, None), ("index,file,x_um,y_um\n", 2, None),
    (f"idx,file,x_um,y_um\n{ROW0}\n", 1, "index"), (f"index,file,x_um\n{ROW0}\n", 1, "y_um"),
    (f"index,file,y_um,x_um\n{ROW0}\n", 1, "x_um"), (f"index,file,x_um,y_um,speed\n{ROW0},3\n", 1, "speed"),
    (f"index,file,x_um,y_um,z_um,z_um\n{ROW0},1,1\n", 1, "z_um"),
    (f"index,file,x_um,y_um,x_meas_um\n{ROW0},0\n", 1, "y_meas_um"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_001.png,abc,0\n", 3, "x_um"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_001.png,40,nan\n", 3, "y_um"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_001.png,1_000,0\n", 3, "x_um"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_001.png,,0\n", 3, "x_um"),
    (f"index,file,x_um,y_um,z_um\n{ROW0},up\n", 2, "z_um"),
    ("index,file,x_um,y_um\n1,frames/frame_000.png,0,0\n", 2, "index"),
    (f"index,file,x_um,y_um\n{ROW0}\n2,frames/frame_001.png,40,0\n", 3, "index"),
    (f"index,file,x_um,y_um\n{ROW0}\n-1,frames/frame_001.png,40,0\n", 3, "index"),
    (f"index,file,x_um,y_um\n{ROW0}\n1.0,frames/frame_001.png,40,0\n", 3, "index"),
    (f"index,file,x_um,y_um\n{ROW0}\n{ROW1},7\n", 3, None),
    (f"index,file,x_um,y_um,x_meas_um,y_meas_um\n{ROW0},0,\n", 2, "x_meas_um"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_000.png,40,0\n", 3, "file"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames/frame_009.png,40,0\n", 3, "file"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,,40,0\n", 3, "file"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,../frame_001.png,40,0\n", 3, "file"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,/etc/passwd,40,0\n", 3, "file"),
    (f"index,file,x_um,y_um\n{ROW0}\n1,frames\\frame_001.png,40,0\n", 3, "file"),
])
def test_manifest_errors_name_line_and_field(files, text, line, field):
    error = rejection(with_manifest(files, text))
    assert where(error) == (FormatError, "manifest.csv", line, field), error.message


def test_a_manifest_that_is_not_utf8_names_the_line(files):
    data = f"index,file,x_um,y_um\n{ROW0}\n".encode() + b"1,frames/fr\xffme.png,0,0\n"
    assert where(rejection({**files, "manifest.csv": data})) == (FormatError, "manifest.csv", 3, None)


def test_manifest_helper_matches_the_contract_header(grid):
    header = manifest_csv(shots=grid[0][:1], names=["a.png"]).splitlines()[0]
    assert header == b"index,file,x_um,y_um,x_meas_um,y_meas_um"
