"""Build capture bundles from virtual-rig frames: a dict of files (easy to spoil in a test), then a ZIP."""

import io
import json
import zipfile
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from rigcal.devices.simulated.rig import build_virtual_rig


@dataclass(frozen=True)
class Shot:
    """One virtual-rig frame with its commanded and read-back stage positions (µm)."""

    image: np.ndarray
    x_um: float
    y_um: float
    x_meas_um: float
    y_meas_um: float


@lru_cache(maxsize=8)
def snap_virtual_grid(*, columns: int = 2, rows: int = 2, width_px: int | None = None, height_px: int | None = None,
                      preset: str = "typical", seed: int = 1) -> tuple[tuple[Shot, ...], dict]:
    """Snap a serpentine grid, stepping half the field of view; return the shots and a capture.json dict."""
    rig = build_virtual_rig(preset=preset, seed=seed)
    if width_px and height_px:
        rig.camera.optics = replace(rig.camera.optics, width_px=width_px, height_px=height_px)
    height, width = rig.camera.shape_px
    um_per_px = rig.nominal_um_per_px
    step_x_um, step_y_um = width * um_per_px / 2.0, height * um_per_px / 2.0
    shots, here = [], (0.0, 0.0)
    for row in range(rows):
        for column in range(columns) if row % 2 == 0 else reversed(range(columns)):
            target = (column * step_x_um, row * step_y_um)
            rig.stage.move_rel(dx_um=target[0] - here[0], dy_um=target[1] - here[1])
            here = target
            image = rig.camera.snap().image
            image.flags.writeable = False
            measured = rig.stage.position()
            shots.append(Shot(image=image, x_um=target[0], y_um=target[1], x_meas_um=measured.x_um,
                              y_meas_um=measured.y_um))
    meta = {"format": "rigcal.capture/1", "kind": "grid", "ruler_pitch_um": 50.0, "image_width": width,
            "image_height": height, "step_x_um": step_x_um, "step_y_um": step_y_um,
            "nominal_um_per_px": um_per_px, "operator": "test", "objective": "virtual 20x"}
    return tuple(shots), meta


def encode_image(image: np.ndarray, *, ext: str = ".png") -> bytes:
    """Encode an image losslessly (.png or .tif)."""
    ok, buffer = cv2.imencode(ext, image)
    assert ok, f"could not encode {ext}"
    return buffer.tobytes()


def manifest_csv(*, shots, names: list[str], measured: bool = True, z_um: list[float] | None = None) -> bytes:
    """The manifest of the shots (index,file,x_um,y_um[,z_um][,x_meas_um,y_meas_um])."""
    header = ["index", "file", "x_um", "y_um"] + (["z_um"] if z_um else []) + (
        ["x_meas_um", "y_meas_um"] if measured else [])
    lines = [",".join(header)]
    for i, (shot, name) in enumerate(zip(shots, names)):
        cells = [str(i), name, repr(shot.x_um), repr(shot.y_um)] + ([repr(z_um[i])] if z_um else [])
        lines.append(",".join(cells + ([repr(shot.x_meas_um), repr(shot.y_meas_um)] if measured else [])))
    return ("\n".join(lines) + "\n").encode()


def bundle_files(*, shots, meta: dict, ext: str = ".png", measured: bool = True, convert=None,
                 z_um: list[float] | None = None) -> dict[str, bytes]:
    """capture.json, manifest.csv and frames/frame_NNN<ext>; `convert` maps each image before encoding."""
    names = [f"frames/frame_{i:03d}{ext}" for i in range(len(shots))]
    files = {"capture.json": json.dumps(meta, indent=2).encode(),
             "manifest.csv": manifest_csv(shots=shots, names=names, measured=measured, z_um=z_um)}
    for shot, name in zip(shots, names):
        files[name] = encode_image(convert(shot.image) if convert else shot.image, ext=ext)
    return files


def fiji_files(*, shots, um_per_px: float, ext: str = ".tif") -> dict[str, bytes]:
    """A Fiji TileConfiguration.txt (positions in pixels) and its tiles."""
    lines = ["# Define the number of dimensions we are working on", "dim = 2", "",
             "# Define the image coordinates"]
    files: dict[str, bytes] = {}
    for i, shot in enumerate(shots):
        name = f"tile_{i:03d}{ext}"
        lines.append(f"{name}; ; ({shot.x_um / um_per_px:.3f}, {shot.y_um / um_per_px:.3f})")
        files[name] = encode_image(shot.image, ext=ext)
    return {"TileConfiguration.txt": ("\n".join(lines) + "\n").encode(), **files}


def zip_bundle(files: dict[str, bytes]) -> bytes:
    """Write the files into a ZIP under exactly the names given (even hostile ones like '../x.png')."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in files.items():
            archive.writestr(zipfile.ZipInfo(name), data)
    return buffer.getvalue()


def make_bundle_zip(*, columns: int = 2, rows: int = 2, width_px: int = 160, height_px: int = 120, **kwargs) -> bytes:
    """A valid small bundle ZIP from the virtual rig."""
    shots, meta = snap_virtual_grid(columns=columns, rows=rows, width_px=width_px, height_px=height_px)
    return zip_bundle(bundle_files(shots=shots, meta=meta, **kwargs))
