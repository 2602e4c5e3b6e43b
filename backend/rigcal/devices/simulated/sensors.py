"""Laser displacement sensors of the virtual gauge rig, and the rotation and beam geometry they share."""

import math
from collections.abc import Callable

import numpy as np

from rigcal.devices.interfaces import DisplacementSensor


def build_rotation(*, rotation_deg) -> np.ndarray:
    """Return Rot_w(θw)·Rot_v(θv)·Rot_u(θu): turn about U, then V, then W (fixed axes), angles in degrees."""
    tu, tv, tw = (math.radians(float(a)) for a in rotation_deg)
    rot_u = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(tu), -math.sin(tu)], [0.0, math.sin(tu), math.cos(tu)]])
    rot_v = np.array([[math.cos(tv), 0.0, math.sin(tv)], [0.0, 1.0, 0.0], [-math.sin(tv), 0.0, math.cos(tv)]])
    rot_w = np.array([[math.cos(tw), -math.sin(tw), 0.0], [math.sin(tw), math.cos(tw), 0.0], [0.0, 0.0, 1.0]])
    # Eq. 14 prints Rot_u·Rot_v·Rot_w, but only this order reproduces the δ of Tables 2–3 (to 1e-4°),
    # so it is what the paper's simulation evidently ran; docs/virtual-rig-gauge.md has the comparison.
    return rot_w @ rot_v @ rot_u


def build_beam_unit(*, angles_deg) -> np.ndarray:
    """Return the beam unit vector (cos α, cos β, cos γ) from its direction angles against U, V, W."""
    cosines = np.cos(np.radians(np.asarray(angles_deg, dtype=float)))
    # Renormalised: angles quoted to 4 decimals (Tables 2–3) give cosines a few 1e-7 off unit length.
    return cosines / np.linalg.norm(cosines)


class VirtualLaserSensor(DisplacementSensor):
    """One simulated laser displacement sensor; its rig supplies each reading (nan when out of range)."""

    def __init__(self, *, name: str, sample_um: Callable[[], float]) -> None:
        super().__init__(name=name)
        self._sample_um = sample_um

    def _do_read_um(self) -> float:
        """Return one reading in µm; nan lets the base class report out of range without faulting."""
        return self._sample_um()
