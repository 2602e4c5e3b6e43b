"""The capture bundle parser (formats/bundles.py): what it accepts, and the refusals that concern the bundle
as a whole (a missing file, the form's nominal scale, frames that disagree with capture.json)."""

import json

import cv2
import numpy as np
import pytest

from rigcal.formats.bundle_export import ExportFrame, write_bundle_zip
from rigcal.formats.bundles import parse_bundle_folder
from rigcal.formats.errors import FormatError
from tests.formats.helpers import H, W, parse, positions, rejection, where, with_json, with_manifest
from tests.helpers_bundles import bundle_files, encode_image


def test_a_virtual_rig_bundle_parses_with_meta_frames_and_positions(grid, files):
    shots, _meta = grid
    bundle = parse(files)
    assert bundle.layout == "rigcal" and len(bundle.frames) == 4
    assert bundle.meta["format"] == "rigcal.capture/1" and bundle.meta["kind"] == "grid"
    assert bundle.meta["operator"] == "test" and bundle.meta["objective"] == "virtual 20x", "extra keys kept"
    assert bundle.meta["camera_pixel_um"] is None and bundle.meta["start_dir"] is None
    for i, (frame, shot) in enumerate(zip(bundle.frames, shots)):
        assert frame.index == i and frame.file_name == f"frames/frame_{i:03d}.png"
        assert np.array_equal(frame.image, shot.image) and frame.bit_depth == 8
        assert (frame.x_um, frame.y_um, frame.x_meas_um, frame.y_meas_um) == (
            shot.x_um, shot.y_um, shot.x_meas_um, shot.y_meas_um)
        assert frame.z_um is None and not frame.image.flags.writeable


@pytest.mark.parametrize("ext", [".png", ".tif"])
@pytest.mark.parametrize("bits", [8, 16])
def test_png_and_tiff_at_8_and_16_bit(grid, ext, bits):
    shots, meta = grid
    convert = (lambda im: im.astype(np.uint16) * 257) if bits == 16 else None
    bundle = parse(bundle_files(shots=shots, meta=meta, ext=ext, convert=convert))
    assert all(frame.bit_depth == bits for frame in bundle.frames)
    expected = convert(shots[2].image) if convert else shots[2].image
    assert bundle.frames[2].image.dtype == expected.dtype and np.array_equal(bundle.frames[2].image, expected)


@pytest.mark.parametrize("ext", [".png", ".tif"])
@pytest.mark.parametrize("code", [cv2.COLOR_GRAY2BGR, cv2.COLOR_GRAY2BGRA])
def test_colour_frames_become_grayscale(grid, ext, code):
    shots, meta = grid
    bundle = parse(bundle_files(shots=shots, meta=meta, ext=ext, convert=lambda im: cv2.cvtColor(im, code)))
    assert bundle.frames[0].image.shape == (H, W) and np.array_equal(bundle.frames[0].image, shots[0].image)


def test_a_truly_coloured_frame_uses_the_luma_weights(grid, files):
    bgr = np.zeros((H, W, 3), np.uint8)
    bgr[..., 2] = 200  # pure red
    bundle = parse({**files, "frames/frame_001.png": encode_image(bgr)})
    assert bundle.frames[1].image.shape == (H, W)
    assert np.array_equal(bundle.frames[1].image, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))


def test_optional_columns_z_and_no_read_back(grid):
    shots, meta = grid
    bundle = parse(bundle_files(shots=shots, meta=meta, measured=False, z_um=[1.0, 2.0, 3.0, 4.5]))
    assert [f.z_um for f in bundle.frames] == [1.0, 2.0, 3.0, 4.5]
    assert all(f.x_meas_um is None and f.y_meas_um is None for f in bundle.frames)


def test_empty_optional_cells_bom_crlf_and_column_order(files):
    text = ("\ufeffindex,file,x_um,y_um,y_meas_um,x_meas_um,z_um\r\n0,frames/frame_000.png,0,0,,,\r\n"
            "1, frames/frame_001.png ,40.0,0,0.5,39.5,-2e1\r\n")
    bundle = parse(with_manifest(files, text))
    assert bundle.frames[0].x_meas_um is None and bundle.frames[0].z_um is None
    assert (bundle.frames[1].x_meas_um, bundle.frames[1].y_meas_um, bundle.frames[1].z_um) == (39.5, 0.5, -20.0)


def test_format_defaults_and_the_manifest_wins_over_step_values(files):
    meta = json.loads(files["capture.json"])
    del meta["format"]
    meta["step_x_um"] = 999.0
    bundle = parse({**files, "capture.json": json.dumps(meta).encode()})
    assert bundle.meta["format"] == "rigcal.capture/1"
    assert bundle.meta["step_x_um"] == 999.0 and bundle.meta["manifest_step_x_um"] == 20.0
    assert bundle.meta["manifest_step_y_um"] == 15.0
    assert [f.x_um for f in bundle.frames] == [0.0, 20.0, 20.0, 0.0]


def test_nullable_values_and_the_form_nominal_fills_a_null(files):
    spoiled = with_json(files, nominal_um_per_px=None, ruler_pitch_um=None, start_dir={"x": 1, "y": -1},
                        camera_pixel_um=3.45, objective_magnification=20)
    assert parse(spoiled).meta["nominal_um_per_px"] is None
    bundle = parse(spoiled, nominal_um_per_px=0.5)
    assert bundle.meta["nominal_um_per_px"] == 0.5 and bundle.meta["objective_magnification"] == 20.0
    assert bundle.meta["start_dir"] == {"x": 1, "y": -1} and bundle.meta["camera_pixel_um"] == 3.45


def test_a_zipped_folder_and_macos_litter_are_accepted(files):
    nested = {f"my capture/{name}": data for name, data in files.items()}
    nested["__MACOSX/my capture/._capture.json"] = b"junk"
    nested["my capture/.DS_Store"] = b"junk"
    assert len(parse(nested).frames) == 4


def test_a_folder_parses_like_the_zip(tmp_path, files):
    for name, data in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    from_folder, from_zip = parse_bundle_folder(path=tmp_path), parse(files)
    assert from_folder.meta == from_zip.meta
    assert all(np.array_equal(a.image, b.image) for a, b in zip(from_folder.frames, from_zip.frames))


def test_write_bundle_zip_reads_back(grid, files):
    bundle = parse(files)
    exported = [ExportFrame(file_name=f.file_name.replace(".png", ".tif"), png=encode_image(f.image), x_um=f.x_um,
                            y_um=f.y_um, x_meas_um=f.x_meas_um, y_meas_um=f.y_meas_um) for f in bundle.frames]
    back = parse(write_bundle_zip(meta=bundle.meta, frames=exported))
    assert back.meta == bundle.meta
    assert [f.file_name for f in back.frames] == [f.file_name for f in bundle.frames], ".tif renamed to .png"
    assert all(np.array_equal(a.image, b.image) and positions(a) == positions(b) for a, b in zip(back.frames, bundle.frames))


def test_a_form_nominal_that_disagrees_or_is_not_positive(files):
    assert where(rejection(files, nominal_um_per_px=0.6)) == (FormatError, "capture.json", None, "nominal_um_per_px")
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        assert where(rejection(files, nominal_um_per_px=bad)) == (FormatError, None, None, "nominal_um_per_px")


def test_missing_capture_json_or_manifest(files):
    assert where(rejection({k: v for k, v in files.items() if k != "capture.json"})) == (FormatError, "capture.json", None,
                                                                                           None)
    assert where(rejection({k: v for k, v in files.items() if k != "manifest.csv"})) == (FormatError, "manifest.csv", None,
                                                                                           None)


def test_a_frame_size_other_than_capture_json_names_the_field(files):
    error = rejection({**files, "frames/frame_002.png": encode_image(np.zeros((H, W + 1), np.uint8))})
    assert where(error) == (FormatError, "frames/frame_002.png", None, "image_width") and "81×60" in error.message
    error = rejection(with_json(files, image_height=61))
    assert where(error) == (FormatError, "frames/frame_000.png", None, "image_height")
