"""What the virtual gauge rig adds to a reading's geometry: seeded noise of the configured σ, paired gross
errors, and out of range (past a sensor's span, or its spot off the test face) as a transient refusal."""

import math

import numpy as np
import pytest

from rigcal.devices.errors import DeviceError
from rigcal.devices.simulated.gauge import (
    PAPER_EXPERIMENT_BLOCK_MM,
    GaugeTruth,
    VirtualGaugeRig,
    gauge_truth_from_angles,
    simulate_sweep,
)


def test_noise_has_configured_sigma():
    """4000 reads per sensor: the sample σ has a standard error of σ/√(2N) ≈ 1.1 %; we allow 5 %."""
    rig = VirtualGaugeRig(truth=gauge_truth_from_angles(xy_deg=85.682, xz_deg=85.682, yz_deg=85.682), seed=7)
    rig.move_abs(x_um=1200.0, y_um=-800.0, z_um=300.0)
    true = np.array(rig.read_true_um())
    reads = np.array([rig.read_um() for _ in range(4000)]) - true
    assert np.all(np.abs(reads.std(axis=0, ddof=1) / 10.0 - 1.0) < 0.05)
    assert np.all(np.abs(reads.mean(axis=0)) < 5 * 10.0 / math.sqrt(4000))
    assert abs(np.corrcoef(reads.T)[0, 1]) < 0.06  # independent sensors (|r| ≈ 4.4 standard errors)


def test_seeded_and_deterministic():
    truth = gauge_truth_from_angles(xy_deg=88.578, xz_deg=88.578, yz_deg=88.578)
    one = simulate_sweep(rig=VirtualGaugeRig(truth=truth, seed=3), points_per_axis=5)
    two = simulate_sweep(rig=VirtualGaugeRig(truth=truth, seed=3), points_per_axis=5)
    other = simulate_sweep(rig=VirtualGaugeRig(truth=truth, seed=4), points_per_axis=5)
    assert one == two
    assert one != other


def test_gross_errors_are_seeded_and_paired():
    base = GaugeTruth()
    gross = GaugeTruth(gross_probability=0.1, gross_magnitude_um=200.0)
    clean_rig, gross_rig = VirtualGaugeRig(truth=base, seed=11), VirtualGaugeRig(truth=gross, seed=11)
    clean = np.array([clean_rig.read_um() for _ in range(4000)])
    dirty = np.array([gross_rig.read_um() for _ in range(4000)])
    diff = dirty - clean
    # Same seed, same noise draws: the difference is exactly 0 or ±200 µm.
    assert np.all(np.isclose(np.abs(diff), 0.0, atol=1e-9) | np.isclose(np.abs(diff), 200.0, atol=1e-9))
    rate = np.mean(np.abs(diff) > 100.0, axis=0)
    assert np.all(np.abs(rate - 0.1) < 0.02)  # binomial standard error ≈ 0.005
    signs = np.sign(diff[np.abs(diff) > 100.0])
    assert 0.4 < np.mean(signs > 0) < 0.6


def test_out_of_range_is_detected_and_transient():
    rig = VirtualGaugeRig(truth=GaugeTruth())
    rig.move_abs(x_um=5000.0, y_um=0.0, z_um=0.0)
    assert rig.sensors["A"].read_um() == pytest.approx(5000.0, abs=60.0)  # the edge itself is in range
    rig.move_abs(x_um=5001.0, y_um=0.0, z_um=0.0)
    with pytest.raises(DeviceError, match="out of range"):
        rig.sensors["A"].read_um()
    with pytest.raises(DeviceError):
        rig.read_um()
    assert rig.sensors["A"].fault is None  # out of range is not a device fault
    rig.sensors["B"].read_um()
    rig.move_abs(x_um=-4000.0, y_um=0.0, z_um=0.0)
    assert rig.sensors["A"].read_um() == pytest.approx(-4000.0, abs=60.0)
    with pytest.raises(DeviceError):
        simulate_sweep(rig=VirtualGaugeRig(), points_per_axis=5, span_um=10100.0)


def test_beam_leaving_the_test_surface_is_out_of_range():
    """On the §5 block (90 × 5 × 5 mm), a 3 mm Y move walks sensor A's spot off its 5 mm face."""
    rig = VirtualGaugeRig(truth=GaugeTruth(block_size_mm=PAPER_EXPERIMENT_BLOCK_MM))
    rig.move_abs(x_um=0.0, y_um=2400.0, z_um=0.0)
    rig.sensors["A"].read_um()
    rig.move_abs(x_um=0.0, y_um=3000.0, z_um=0.0)
    with pytest.raises(DeviceError, match="out of range"):
        rig.sensors["A"].read_um()
    rig.sensors["B"].read_um()  # B's face is 90 mm long along the travel that matters to it
