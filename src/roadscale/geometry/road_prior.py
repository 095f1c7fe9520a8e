"""The flat-road prior: where each pixel's ray meets a level road at camera height h.

This is how the paper selects candidate road pixels without using the
predicted depth: from K and h alone, every pixel below the horizon has a
position (X, Z) on a flat road Y = h (Y points down), and only pixels with
|X| < max_lateral and Z < max_distance are used for the plane fit.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .backproject import pixel_rays
from .intrinsics import as_intrinsics

__all__ = ["flat_road_xz", "flat_road_window", "flat_road_depth"]


def _check_height(camera_height: float) -> float:
    h = float(camera_height)
    if not np.isfinite(h) or h <= 0:
        raise InputError(f"camera height must be a positive number of metres, got {camera_height}")
    return h


def flat_road_xz(K: np.ndarray, shape: tuple[int, int], camera_height: float) -> np.ndarray:
    """Flat-road position of every pixel.

    Args:
        K: (3, 3) pixel intrinsics.
        shape: (H, W).
        camera_height: h > 0, metres above the road.

    Returns:
        (H, W, 2) float64 (X, Z) in metres; NaN for pixels at or above the
        horizon (their ray never meets the road ahead).
    """
    h = _check_height(camera_height)
    rays = pixel_rays(K, shape)
    y = rays[..., 1]
    out = np.full(rays.shape[:2] + (2,), np.nan)
    below = y > 0
    z = h / y[below]
    out[below, 0] = rays[..., 0][below] * z
    out[below, 1] = z
    return out


def flat_road_window(
    K: np.ndarray,
    shape: tuple[int, int],
    camera_height: float,
    max_distance: float = 30.0,
    max_lateral: float = 3.0,
) -> np.ndarray:
    """(H, W) bool: pixels whose flat-road position has |X| < max_lateral and Z < max_distance.

    Computed separably, without the (H, W, 2) positions: a ray (x, y, 1) meets
    the road Y = h at Z = h / y and X = x h / y, so Z < D <=> y > h / D and
    |X| < L <=> |x| < L y / h (pixels at or above the horizon, y <= 0, fail both).
    """
    h = _check_height(camera_height)
    if not (max_distance > 0 and max_lateral > 0):
        raise InputError(f"max_distance and max_lateral must be > 0, got {max_distance}, {max_lateral}")
    K = as_intrinsics(K)
    rows, cols = shape
    y = (np.arange(rows) - K[1, 2]) / K[1, 1]
    x = (np.arange(cols)[None, :] - K[0, 2] - K[0, 1] * y[:, None]) / K[0, 0]
    near = y > h / max_distance
    return near[:, None] & (np.abs(x) < (max_lateral / h) * y[:, None])


def flat_road_depth(K: np.ndarray, shape: tuple[int, int], camera_height: float) -> np.ndarray:
    """(H, W) depth (camera Z, metres) of a level road at ``camera_height``; NaN at/above the horizon."""
    return flat_road_xz(K, shape, camera_height)[..., 1]
