"""Camera pitch and roll relative to a road plane.

Sign convention (tested): the road normal n (unit, pointing down, in camera
coordinates) of a camera with pitch p and roll r is

    n = (sin r, cos r cos p, cos r sin p)

- pitch > 0: the camera looks down towards the road (its optical axis points
  below the road's horizon, so the down direction has a +Z component);
- roll > 0: the camera is rotated clockwise about its forward axis as seen
  from behind, i.e. its right side (+X) is lower (the down direction has a +X
  component).

A level camera has n = (0, 1, 0) and pitch = roll = 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pitch_roll_from_normal", "normal_from_pitch_roll", "tilt_from_vertical"]


def pitch_roll_from_normal(normal: np.ndarray) -> tuple[float, float]:
    """(pitch_deg, roll_deg) of the camera relative to a plane with down-pointing ``normal`` (3,)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    pitch = np.degrees(np.arctan2(n[2], n[1]))
    roll = np.degrees(np.arcsin(np.clip(n[0], -1.0, 1.0)))
    return float(pitch), float(roll)


def normal_from_pitch_roll(pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Unit down-pointing road normal (3,) in camera coordinates for a camera pitch and roll."""
    p, r = np.radians(pitch_deg), np.radians(roll_deg)
    return np.array([np.sin(r), np.cos(r) * np.cos(p), np.cos(r) * np.sin(p)])


def tilt_from_vertical(normal: np.ndarray) -> float:
    """Angle in degrees between ``normal`` and the camera's down axis (0, 1, 0)."""
    n = np.asarray(normal, dtype=np.float64)
    # atan2 of |n x y| and n . y: arccos(n_y) loses all precision for tilts below ~1e-6 deg.
    return float(np.degrees(np.arctan2(np.hypot(n[0], n[2]), n[1])))
