"""Small helpers shared by the tests."""

import numpy as np

from roadscale.synth.plane_points import noisy_plane_points


def noisy_plane(n=5000, outlier_ratio=0.3, sigma=0.02, offset=1.65, pitch=1.2, roll=1.6, rng=None):
    return noisy_plane_points(n, outlier_ratio, sigma, offset, pitch, roll, rng)


def angle_deg(a, b):
    """Angle between two directions, ignoring their sign, in degrees."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), -1.0, 1.0))))
