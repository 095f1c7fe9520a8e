"""Pinhole intrinsics: validation, rescaling, Monodepth2's normalised form.

All matrices here are 3x3 *pixel* intrinsics ``K`` for the array they are used
with. Pixel centres sit at integer coordinates (OpenCV and KITTI convention).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = [
    "as_intrinsics",
    "rescale_intrinsics",
    "intrinsics_from_normalized",
    "intrinsics_to_normalized",
    "MONODEPTH2_KITTI_K_NORMALIZED",
    "MIN_FOCAL_FRACTION",
]

#: A focal length under this fraction of the image side means a field of view over 174 deg:
#: a focal given in millimetres or in normalised units (Monodepth2's), not in pixels.
MIN_FOCAL_FRACTION = 0.05

#: The normalised intrinsics Monodepth2 trains KITTI with (multiply row 0 by W, row 1 by H).
MONODEPTH2_KITTI_K_NORMALIZED = np.array(
    [[0.58, 0.0, 0.5, 0.0], [0.0, 1.92, 0.5, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def as_intrinsics(K: np.ndarray) -> np.ndarray:
    """Check and return ``K`` as a float64 (3, 3) pixel intrinsics matrix.

    Accepts (3, 3), or (3, 4) / (4, 4) projection-like matrices whose top-left
    3x3 block is taken. Raises ``ValueError`` on a wrong shape, non-finite
    entries, non-positive focal lengths or a last row other than (0, 0, 1).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.ndim != 2 or K.shape[0] not in (3, 4) or K.shape[1] not in (3, 4):
        raise InputError(f"K must be a 3x3 intrinsics matrix, got shape {K.shape}")
    K = K[:3, :3]
    if not np.all(np.isfinite(K)):
        raise InputError(f"K has non-finite entries: {K.tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"K must have positive focal lengths, got fx={K[0, 0]}, fy={K[1, 1]}")
    a, b, c = K[2].tolist()  # np.allclose(K[2], (0, 0, 1)) on three floats, without its overhead
    if not (abs(a) <= 1e-8 and abs(b) <= 1e-8 and abs(c - 1.0) <= 1e-8 + 1e-5):
        raise InputError(f"K's last row must be (0, 0, 1), got {K[2].tolist()}")
    return K


def rescale_intrinsics(K: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Intrinsics of an image resized from ``from_size`` to ``to_size``.

    Sizes are (height, width) in pixels. Resizing maps pixel edges to pixel
    edges (as cv2/PIL/torch ``align_corners=False`` do), so a pixel centre u
    moves to (u + 0.5) * sx - 0.5.

    Returns a new (3, 3) float64 matrix.
    """
    K = as_intrinsics(K)
    (h0, w0), (h1, w1) = from_size, to_size
    if min(h0, w0, h1, w1) <= 0:
        raise InputError(f"image sizes must be positive, got {from_size} -> {to_size}")
    sx, sy = w1 / w0, h1 / h0
    out = K.copy()
    out[0, 0] *= sx
    out[0, 1] *= sx
    out[1, 1] *= sy
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def intrinsics_from_normalized(K_normalized: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pixel K from Monodepth2's normalised intrinsics.

    Monodepth2 stores K with row 0 divided by the width and row 1 by the
    height, and multiplies them back without any half-pixel shift; this does
    the same so that results agree with its trainer. ``size`` is (H, W).
    """
    Kn = np.asarray(K_normalized, dtype=np.float64)[:3, :3].copy()
    h, w = size
    Kn[0] *= w
    Kn[1] *= h
    return as_intrinsics(Kn)


def intrinsics_to_normalized(K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Monodepth2's 4x4 normalised form of a pixel K for an image of ``size`` (H, W)."""
    K = as_intrinsics(K)
    h, w = size
    out = np.eye(4)
    out[:3, :3] = K
    out[0, :3] /= w
    out[1, :3] /= h
    return out
