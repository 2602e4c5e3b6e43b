"""The virtual gauge-block rig: axis geometry, sensor physics, sweep rows and CSV, simulated time (its noise,
gross errors and range: test_gauge_noise_and_range.py)."""

import csv
import io
import math

import numpy as np
import pytest

from rigcal.devices.clock import SimClock
from rigcal.devices.simulated.gauge import (
    CSV_COLUMNS,
    TABLE4_ANGLES_DEG,
    GaugeTruth,
    VirtualGaugeRig,
    compute_reading_gain,
    gauge_truth_from_angles,
    simulate_sweep,
    sweep_to_csv,
    true_angles_deg,
)
from rigcal.devices.simulated.sensors import build_beam_unit, build_rotation
from rigcal.errors import ValidationError

ASYMMETRIC_DEG = [(89.5, 90.3, 88.1), (91.2, 87.0, 93.5), (85.0, 95.0, 90.0)]
ALL_CASES_DEG = [(a, a, a) for a in TABLE4_ANGLES_DEG] + ASYMMETRIC_DEG


def quiet_truth(**fields) -> GaugeTruth:
    """Return a truth without sensor noise, other fields as given."""
    angles = fields.pop("angles_deg", (90.0, 90.0, 90.0))
    return gauge_truth_from_angles(xy_deg=angles[0], xz_deg=angles[1], yz_deg=angles[2],
                                   noise_sigma_um=0.0, **fields)


def axes_of(truth: GaugeTruth) -> np.ndarray:
    """Return the axis units as rows."""
    return np.array([truth.x_axis_unit, truth.y_axis_unit, truth.z_axis_unit])


def fit_direction(points: np.ndarray) -> np.ndarray:
    """Return the unit direction of the least-squares line through points, oriented along the sweep."""
    centred = points - points.mean(axis=0)
    direction = np.linalg.svd(centred)[2][0]
    return direction if direction @ (points[-1] - points[0]) > 0 else -direction


# --- axis triple ---------------------------------------------------------------------------------


@pytest.mark.parametrize("angles", ALL_CASES_DEG)
def test_axis_triple_reproduces_angles(angles):
    truth = gauge_truth_from_angles(xy_deg=angles[0], xz_deg=angles[1], yz_deg=angles[2])
    got = true_angles_deg(truth)
    for key, want in zip(("xy", "xz", "yz"), angles):
        assert abs(got[key] - want) < 1e-9
    axes = axes_of(truth)
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-15)
    assert truth.x_axis_unit == (1.0, 0.0, 0.0)
    assert truth.y_axis_unit[2] == 0.0 and truth.y_axis_unit[1] > 0
    assert np.linalg.det(axes.T) > 0  # right-handed


def test_frame_rotation_keeps_angles():
    truth = gauge_truth_from_angles(xy_deg=88.578, xz_deg=87.0, yz_deg=89.0, frame_rotation_deg=(3.0, -2.0, 7.0))
    got = true_angles_deg(truth)
    assert abs(got["xy"] - 88.578) < 1e-9 and abs(got["xz"] - 87.0) < 1e-9 and abs(got["yz"] - 89.0) < 1e-9
    assert truth.x_axis_unit != (1.0, 0.0, 0.0)


@pytest.mark.parametrize("angles", [(30.0, 30.0, 90.0), (90.0, 90.0, 0.0), (10.0, 170.0, 90.0)])
def test_impossible_angles_are_rejected(angles):
    with pytest.raises(ValidationError):
        gauge_truth_from_angles(xy_deg=angles[0], xz_deg=angles[1], yz_deg=angles[2])


def test_truth_validation():
    with pytest.raises(ValidationError, match="unit"):
        GaugeTruth(x_axis_unit=(1.1, 0.0, 0.0))
    with pytest.raises(ValidationError, match="left-handed"):
        GaugeTruth(z_axis_unit=(0.0, 0.0, -1.0))
    with pytest.raises(ValidationError, match="cos"):
        GaugeTruth(beam_a_angles_deg=(5.0, 90.0, 90.0))
    with pytest.raises(ValidationError, match="does not face"):
        GaugeTruth(beam_b_angles_deg=(90.0, 180.0, 90.0))
    with pytest.raises(ValidationError):
        GaugeTruth(gross_probability=1.5)


# --- sensor physics ------------------------------------------------------------------------------


@pytest.mark.parametrize("angles", [(82.728, 82.728, 82.728), (91.2, 87.0, 93.5)])
def test_sweep_reads_axis_projected_on_beams(angles):
    truth = quiet_truth(angles_deg=angles)
    rows = simulate_sweep(rig=VirtualGaugeRig(truth=truth), points_per_axis=9, span_um=8000.0)
    axes = axes_of(truth)
    for i, axis in enumerate("XYZ"):
        moved = [r for r in rows if r["axis"] == axis]
        for row in moved:
            travel_um = row[("x_um", "y_um", "z_um")[i]]
            reading = np.array([row["u_um"], row["v_um"], row["w_um"]])
            # No mounting rotations: each beam is a lab axis, so the readings are the projections.
            assert np.allclose(reading, travel_um * axes[i], atol=1e-9)
    x_rows = [r for r in rows if r["axis"] == "X"]
    assert x_rows[-1]["u_um"] - x_rows[0]["u_um"] == pytest.approx(8000.0, abs=1e-9)


def test_readings_grow_along_plus_uvw():
    for truth in (quiet_truth(angles_deg=(84.213, 84.213, 84.213)),
                  quiet_truth(angles_deg=(88.0, 91.0, 89.0), block_rotation_deg=(2.0, -1.5, 3.0),
                              beam_a_angles_deg=(3.0, 87.0, 90.0))):
        rig = VirtualGaugeRig(truth=truth)
        base = np.array(rig.read_true_um())
        for k in range(3):
            step = np.zeros(3)
            step[k] = 100.0  # µm along +U, +V or +W of the lab (sensor) frame
            cmd = np.linalg.solve(axes_of(truth).T, step)
            rig.move_abs(x_um=cmd[0], y_um=cmd[1], z_um=cmd[2])
            assert np.allclose(rig.displacement_um(), step, atol=1e-9)
            delta = np.array(rig.read_true_um()) - base
            assert delta[k] > 90.0
            if truth.block_rotation_deg == (0.0, 0.0, 0.0):
                assert delta[k] == pytest.approx(100.0, abs=1e-9)
                assert np.allclose(np.delete(delta, k), 0.0, atol=1e-9)


def test_tilted_beam_reads_distance_along_beam():
    rig = VirtualGaugeRig(truth=quiet_truth(beam_a_angles_deg=(5.0, 85.0, 90.0)))
    assert rig.read_true_um()[0] == pytest.approx(0.0, abs=1e-9)  # set to its stand-off at the origin
    rig.move_abs(x_um=1000.0, y_um=0.0, z_um=0.0)
    assert rig.read_true_um()[0] == pytest.approx(1000.0 / math.cos(math.radians(5.0)), abs=1e-9)


def test_readings_match_vertex_geometry():
    """Rebuild the block from eq. 13's vertices (mirrored through P6) and intersect the beams by hand."""
    truth = quiet_truth(angles_deg=(87.137, 88.0, 86.5), block_rotation_deg=(4.0, -3.0, 5.0),
                        block_size_mm=(20.0, 12.0, 8.0), beam_a_angles_deg=(4.0, 86.0, 90.0),
                        beam_b_angles_deg=(90.0, 3.0, 87.0), beam_c_angles_deg=(88.0, 90.0, 2.0),
                        origin_reading_um=(-1000.0, 500.0, 0.0))
    length, width, height = (1000.0 * s for s in truth.block_size_mm)
    vertices = -np.array([[0, 0, length, length, 0, 0, length, length], [width, 0, 0, width, width, 0, 0, width],
                          [height, height, height, height, 0, 0, 0, 0]])  # columns P1..P8
    vertices = build_rotation(rotation_deg=truth.block_rotation_deg) @ vertices
    faces = [(2, 3, 7, 6), (0, 4, 7, 3), (0, 1, 2, 3)]  # Plane3487, Plane1584, Plane1234 (0-based)
    beams = [build_beam_unit(angles_deg=a) for a in
             (truth.beam_a_angles_deg, truth.beam_b_angles_deg, truth.beam_c_angles_deg)]
    standoff_um = 1000.0 * truth.standoff_mm
    origins = [vertices[:, list(f)].mean(axis=1) - (standoff_um + r0) * n
               for f, n, r0 in zip(faces, beams, truth.origin_reading_um)]
    rig = VirtualGaugeRig(truth=truth)
    for cmd in [(0.0, 0.0, 0.0), (1500.0, -700.0, 2200.0), (-3000.0, 2500.0, -400.0)]:
        rig.move_abs(x_um=cmd[0], y_um=cmd[1], z_um=cmd[2])
        disp = axes_of(truth).T @ np.array(cmd)
        want = []
        for f, n, o in zip(faces, beams, origins):
            p0, p1, p2 = (vertices[:, i] + disp for i in f[:3])
            normal = np.cross(p1 - p0, p2 - p0)
            want.append((p0 - o) @ normal / (n @ normal) - standoff_um)
        assert np.allclose(rig.read_true_um(), want, atol=1e-6)
        gain_um = compute_reading_gain(truth=truth) @ np.array(cmd) + np.array(truth.origin_reading_um)
        assert np.allclose(rig.read_true_um(), gain_um, atol=1e-6)


# Paper 001 Tables 2–3, one row per case: θ (= θu = θv = θw), sensor A's angles (α_a, β_a = γ_a), the
# X trajectory's angles (α_u1, β_u1 = γ_u1) (B, C, Y, Z are the same, permuted), and δ (α, β, γ) in degrees.
TABLE_2_3 = [
    (1.0, (0.9965, 89.2954), (1.0006, 89.2925), (0.0, 0.0001, 0.0)),
    (2.0, (1.9925, 88.5912), (2.0006, 88.5855), (-0.0002, 0.0003, 0.0001)),
    (3.0, (2.9972, 87.8812), (2.9994, 87.8796), (-0.0014, 0.0012, 0.0003)),
    (4.0, (4.0000, 87.1727), (4.0063, 87.1683), (-0.0043, 0.0037, 0.0009)),
    (5.0, (4.9905, 86.4734), (5.0008, 86.4662), (-0.0103, 0.0088, 0.0024)),
    (6.0, (5.9978, 85.7628), (6.0022, 85.7597), (-0.0208, 0.0182, 0.0052)),
    (7.0, (7.0013, 85.0555), (6.9900, 85.0634), (-0.0376, 0.0331, 0.0098)),
    (8.0, (8.0005, 84.3520), (8.0032, 84.3501), (-0.0622, 0.0557, 0.0174)),
    (9.0, (8.9997, 83.6494), (9.0016, 83.6481), (-0.0967, 0.0876, 0.0286)),
    (10.0, (10.0002, 82.9468), (10.0003, 82.9468), (-0.1427, 0.1312, 0.0448)),  # Table 3 misprints γ_c
]


@pytest.mark.parametrize("theta_deg, sensor, trajectory, delta_deg", TABLE_2_3)
def test_mounting_rotations_reproduce_tables_2_3(theta_deg, sensor, trajectory, delta_deg):
    """A noise-free sweep, line-fitted, gives the paper's δ to 2e-4° (its inputs are rounded to 1e-4°)."""
    def angles(pair, k):
        return tuple(np.roll([pair[0], pair[1], pair[1]], k))

    units = [tuple(build_beam_unit(angles_deg=angles(trajectory, k))) for k in range(3)]
    truth = GaugeTruth(x_axis_unit=units[0], y_axis_unit=units[1], z_axis_unit=units[2],
                       block_rotation_deg=(theta_deg,) * 3, beam_a_angles_deg=angles(sensor, 0),
                       beam_b_angles_deg=angles(sensor, 1), beam_c_angles_deg=angles(sensor, 2),
                       noise_sigma_um=0.0)
    rows = simulate_sweep(rig=VirtualGaugeRig(truth=truth), points_per_axis=25, span_um=8000.0)
    fitted = [fit_direction(np.array([[r["u_um"], r["v_um"], r["w_um"]] for r in rows if r["axis"] == a]))
              for a in "XYZ"]
    true = true_angles_deg(truth)
    for (i, j), key, want in zip(((0, 1), (0, 2), (1, 2)), ("xy", "xz", "yz"), delta_deg):
        measured = math.degrees(math.acos(float(fitted[i] @ fitted[j])))
        assert measured - true[key] == pytest.approx(want, abs=2e-4)


# --- sweep rows, CSV, clock ----------------------------------------------------------------------


def test_default_sweep_rows_and_csv():
    rig = VirtualGaugeRig(truth=gauge_truth_from_angles(xy_deg=82.728, xz_deg=82.728, yz_deg=82.728), seed=5)
    rows = simulate_sweep(rig=rig)
    assert len(rows) == 75
    assert [r["axis"] for r in rows] == ["X"] * 25 + ["Y"] * 25 + ["Z"] * 25
    assert all(set(r) == set(CSV_COLUMNS) for r in rows)
    for i, axis in enumerate("XYZ"):
        moved = [r for r in rows if r["axis"] == axis]
        keys = ("x_um", "y_um", "z_um")
        assert np.allclose([r[keys[i]] for r in moved], np.linspace(-5000.0, 5000.0, 25))
        assert all(r[k] == 0.0 for r in moved for k in keys if k != keys[i])
    assert rig.position_um() == (0.0, 0.0, 0.0)
    text = sweep_to_csv(rows)
    lines = text.splitlines()
    assert lines[0] == "axis,x_um,y_um,z_um,u_um,v_um,w_um"
    assert len(lines) == 76 and text.endswith("\n")
    parsed = list(csv.DictReader(io.StringIO(text)))
    for row, back in zip(rows, parsed):
        assert back["axis"] == row["axis"]
        assert all(abs(float(back[k]) - row[k]) <= 5e-5 for k in CSV_COLUMNS[1:])


def test_csv_rejects_bad_rows():
    with pytest.raises(ValidationError, match="lacks"):
        sweep_to_csv([{"axis": "X", "x_um": 0.0}])
    with pytest.raises(ValidationError, match="axis"):
        sweep_to_csv([dict.fromkeys(CSV_COLUMNS, 0.0) | {"axis": "Q"}])
    with pytest.raises(ValidationError):
        simulate_sweep(rig=VirtualGaugeRig(), points_per_axis=1)


def test_moves_take_simulated_time():
    clock = SimClock()
    rig = VirtualGaugeRig(clock=clock)
    rig.move_abs(x_um=2000.0, y_um=-1000.0, z_um=0.0)
    assert clock.now_s() == pytest.approx(2000.0 / 2000.0 + 0.05)
    with pytest.raises(ValidationError):
        rig.move_abs(x_um=math.nan, y_um=0.0, z_um=0.0)
