"""The bundle-format tests' frames: four small virtual-rig frames (2 × 2, half-overlap) and their bundle."""

import pytest

from tests.formats.helpers import H, W
from tests.helpers_bundles import bundle_files, snap_virtual_grid


@pytest.fixture(scope="module")
def grid():
    """The shots and their capture.json dict."""
    return snap_virtual_grid(columns=2, rows=2, width_px=W, height_px=H)


@pytest.fixture
def files(grid):
    """capture.json, manifest.csv and the PNG frames, as a dict of files to spoil."""
    shots, meta = grid
    return bundle_files(shots=shots, meta=dict(meta))
