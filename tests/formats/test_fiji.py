"""Fiji TileConfiguration files (formats/fiji.py): bundles of tiles read with positions in µm, every refusal
naming line and field, and the writer whose text the reader takes back."""

import json
import re

import numpy as np
import pytest

from rigcal.formats.errors import FormatError
from rigcal.formats.fiji import parse_tile_configuration, write_tile_configuration
from tests.formats.helpers import H, W, parse, rejection, where
from tests.helpers_bundles import encode_image, fiji_files


@pytest.mark.parametrize("name", ["TileConfiguration.txt", "TileConfiguration.registered.txt"])
def test_fiji_tile_configuration_converts_pixels_to_um(grid, name):
    shots, _meta = grid
    fiji = fiji_files(shots=shots, um_per_px=0.5)
    fiji[name] = fiji.pop("TileConfiguration.txt")
    bundle = parse(fiji, nominal_um_per_px=0.5)
    assert bundle.layout == "fiji" and bundle.meta["nominal_um_per_px"] == 0.5
    assert [(f.x_um, f.y_um) for f in bundle.frames] == [(s.x_um, s.y_um) for s in shots]
    assert bundle.meta["image_width"] == W and bundle.meta["image_height"] == H
    assert bundle.frames[0].file_name == "tile_000.tif" and bundle.frames[3].x_meas_um is None
    assert bundle.positions_file == name and bundle.positions_kind == "tile"


def test_fiji_with_both_tile_configurations_reads_the_plain_one(grid):
    shots, _ = grid
    fiji = fiji_files(shots=shots, um_per_px=0.5)
    registered = re.sub(r"\(([-\d.]+), ", lambda m: f"({float(m.group(1)) + 3.0:.3f}, ",
                        fiji["TileConfiguration.txt"].decode())  # Fiji moved every tile by 3 px
    fiji["TileConfiguration.registered.txt"] = registered.encode()
    bundle = parse(fiji, nominal_um_per_px=0.5)
    assert bundle.positions_file == "TileConfiguration.txt"
    assert [(f.x_um, f.y_um) for f in bundle.frames] == [(s.x_um, s.y_um) for s in shots]


def test_fiji_with_a_capture_json_keeps_its_metadata(grid):
    shots, _ = grid
    fiji = fiji_files(shots=shots, um_per_px=0.5, ext=".png")
    fiji["capture.json"] = json.dumps({"ruler_pitch_um": 50, "operator": "fiji user"}).encode()
    bundle = parse(fiji, nominal_um_per_px=0.5)
    assert bundle.meta["ruler_pitch_um"] == 50.0 and bundle.meta["operator"] == "fiji user"


def test_fiji_frames_of_differing_sizes_are_refused(grid):
    shots, _ = grid
    fiji = fiji_files(shots=shots, um_per_px=0.5)
    fiji["tile_003.tif"] = encode_image(np.zeros((H + 2, W), np.uint8), ext=".tif")
    error = rejection(fiji, nominal_um_per_px=0.5)
    assert where(error) == (FormatError, "tile_003.tif", None, "image_height") and "tile_000.tif" in error.message


def test_fiji_without_a_nominal_scale_names_the_form_field(grid):
    fiji = fiji_files(shots=grid[0], um_per_px=0.5)
    error = rejection(fiji)
    assert where(error) == (FormatError, "TileConfiguration.txt", None, "nominal_um_per_px")


@pytest.mark.parametrize("text, line, field", [
    ("dim = 3\ntile_000.tif; ; (0, 0, 0)\n", 1, "dim"),
    ("# no dim\ntile_000.tif; ; (0, 0)\n", 2, "dim"),
    ("# only comments\n", 1, "dim"),
    ("dim = 2\n", None, None),
    ("dim = 2\ntile_000.tif; (0, 0)\n", 2, None),
    ("dim = 2\n\ntile_000.tif; 3; (0, 0)\n", 3, "series"),
    ("dim = 2\ntile_000.tif; ; [0, 0]\n", 2, "position"),
    ("dim = 2\ntile_000.tif; ; (zero, 0)\n", 2, "x"),
    ("dim = 2\ntile_000.tif; ; (0, inf)\n", 2, "y"),
    ("dim = 2\ntile_000.tif; ; (0, 0)\ntile_000.tif; ; (1, 0)\n", 3, "file"),
    ("dim = 2\ntile_000.tif; ; (0, 0)\ntile_404.tif; ; (1, 0)\n", 3, "file"),
    ("dim = 2\n../tile_000.tif; ; (0, 0)\n", 2, "file"),
])
def test_fiji_errors_name_line_and_field(grid, text, line, field):
    fiji = fiji_files(shots=grid[0], um_per_px=0.5)
    fiji["TileConfiguration.txt"] = text.encode()
    error = rejection(fiji, nominal_um_per_px=0.5)
    assert where(error) == (FormatError, "TileConfiguration.txt", line, field), error.message


def test_the_written_tile_configuration_reads_back_in_um():
    tiles = [("tile_000.tif", 0.0, 0.0), ("tile_001.tif", -612.25, 3.5), ("sub dir/tile_002.tif", 1e4 / 3, -0.0004)]
    text = write_tile_configuration(tiles=tiles, origin="fitted by a test")
    assert text.splitlines()[3] == "# Define the image coordinates (in pixels), fitted by a test"
    rows = parse_tile_configuration(data=text.encode(), file="TileConfiguration.registered.txt", um_per_px=0.5,
                                    max_rows=10)
    assert [(r.index, r.file) for r in rows] == [(0, "tile_000.tif"), (1, "tile_001.tif"), (2, "sub dir/tile_002.tif")]
    got_um = np.array([(r.x_um, r.y_um) for r in rows])
    expected_um = np.array([(0.0, 0.0), (-306.125, 1.75), (1e4 / 6, 0.0)])
    assert np.abs(got_um - expected_um).max() <= 0.5 * 5e-4  # written to 0.001 px, read at 0.5 µm per px
