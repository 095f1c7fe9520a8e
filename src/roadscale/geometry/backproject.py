"""Pixel rays and back-projection of depth maps (camera frame: X right, Y down, Z forward)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .intrinsics import as_intrinsics

__all__ = [
    "normalized_coordinates",
    "pixel_rays",
    "backproject",
    "backproject_pixels",
    "valid_depth_mask",
    "project",
]


def normalized_coordinates(K: np.ndarray, u, v) -> tuple[np.ndarray, np.ndarray]:
    """The ray (x, y, 1) through pixel (u, v): the one home of the pixel-ray formula.

    y = (v - cy) / fy and x = (u - cx - s y) / fx with s the skew K[0, 1]; ``u`` and ``v``
    broadcast (pass a column of v against a row of u for a grid; without skew x keeps u's
    shape, the same numbers: subtracting 0 s y changes no bit). K must be checked
    (``as_intrinsics``) by the caller.
    """
    y = (v - K[1, 2]) / K[1, 1]
    if K[0, 1] == 0.0:
        return (u - K[0, 2]) / K[0, 0], y
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return x, y


def pixel_rays(K: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Rays through every pixel centre, scaled to unit Z.

    Args:
        K: (3, 3) pixel intrinsics.
        shape: (H, W) of the image.

    Returns:
        (H, W, 3) float64 array of (x, y, 1) with x = (u - cx) / fx and
        y = (v - cy) / fy (a zero-skew K is assumed for speed; skew is applied
        exactly when present).
    """
    K = as_intrinsics(K)
    h, w = shape
    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)
    x, y = normalized_coordinates(K, u[None, :], v[:, None])
    rays = np.empty((h, w, 3))
    rays[..., 1] = y
    rays[..., 0] = x
    rays[..., 2] = 1.0
    return rays


def valid_depth_mask(depth: np.ndarray) -> np.ndarray:
    """Boolean mask of pixels holding a depth: finite and > 0."""
    depth = np.asarray(depth)
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0)


def backproject(depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Back-project a depth map (Z along the optical axis) to camera points.

    Args:
        depth: (H, W) depth (camera Z, any unit).
        K: (3, 3) pixel intrinsics of that map.
        mask: optional (H, W) bool; only those pixels are returned.

    Returns:
        (H, W, 3) points, or (N, 3) points for the masked pixels in row-major
        order, in the unit of ``depth``.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise InputError(f"depth must be (H, W), got shape {depth.shape}")
    if mask is None:
        return pixel_rays(K, depth.shape) * depth[..., None]
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != depth.shape:
        raise InputError(f"mask shape {mask.shape} does not match depth shape {depth.shape}")
    # Only the masked pixels' rays: a full (H, W, 3) ray grid would cost more than the plane fit.
    return backproject_pixels(depth, K, np.flatnonzero(mask))


def backproject_pixels(
    depth: np.ndarray, K: np.ndarray, flat: np.ndarray, checked: bool = False
) -> np.ndarray:
    """(N, 3) camera points of the pixels with row-major indices ``flat`` of an (H, W) depth map.

    ``checked``: K is already a checked float64 (3, 3) matrix (``as_intrinsics``).
    """
    if not checked:
        K = as_intrinsics(K)
    v, u = np.divmod(flat, depth.shape[1])
    z = depth.ravel()[flat]
    x, y = normalized_coordinates(K, u, v)
    points = np.empty((len(z), 3))
    points[:, 0] = x * z
    points[:, 1] = y * z
    points[:, 2] = z
    return points


def project(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Project (..., 3) camera points to (..., 2) pixel coordinates (u, v)."""
    K = as_intrinsics(K)
    points = np.asarray(points, dtype=np.float64)
    uvw = points @ K.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return uvw[..., :2] / uvw[..., 2:3]
