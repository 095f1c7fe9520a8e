"""Road-like 3D point clouds with a known plane and obstacle outliers (tests, benchmarks)."""

from __future__ import annotations

import numpy as np

from ..geometry.orientation import normal_from_pitch_roll
from ..nominal import NOMINAL_CAMERA_HEIGHT

__all__ = ["noisy_plane_points"]


def noisy_plane_points(
    n: int = 5000,
    outlier_ratio: float = 0.3,
    sigma: float = 0.02,
    offset: float = NOMINAL_CAMERA_HEIGHT,
    pitch_deg: float = 1.2,
    roll_deg: float = 1.6,
    rng: np.random.Generator | int | None = None,
):
    """Points on n . p = offset (|X| < 3 m, 4 m < Z < 30 m) with Gaussian noise and outliers.

    Outliers stand 0.1 to 2.5 m above the plane (cars, kerbs, walls): points
    within a few sigma of the plane would be inliers by any definition.

    Returns:
        points (n, 3), the true unit normal (3,), the (n,) bool inlier mask.
    """
    rng = np.random.default_rng(rng)
    normal = normal_from_pitch_roll(pitch_deg, roll_deg)
    forward = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    forward /= np.linalg.norm(forward)
    right = np.cross(normal, forward)
    lateral = rng.uniform(-3.0, 3.0, n)
    ahead = rng.uniform(4.0, 30.0, n)
    points = normal * offset + lateral[:, None] * right + ahead[:, None] * forward
    points += rng.normal(0.0, sigma, (n, 1)) * normal
    k = int(round(outlier_ratio * n))
    out = rng.choice(n, k, replace=False)
    points[out] -= normal * rng.uniform(0.1, 2.5, (k, 1))
    inliers = np.ones(n, dtype=bool)
    inliers[out] = False
    return points, normal, inliers
