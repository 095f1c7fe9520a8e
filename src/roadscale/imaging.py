"""Resizing of 2-D maps (bilinear as cv2 does for values, nearest/any-pooling for masks), and the
grey image feature trackers take."""

from __future__ import annotations

import numpy as np

from .errors import InputError

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["resize_bilinear", "resize_nearest", "resize_mask", "rgb_to_gray"]


def _linear_taps(n_in: int, n_out: int):
    # Pixel-edge aligned (cv2 INTER_LINEAR / align_corners=False), clamped at the borders.
    src = (np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5
    src = np.clip(src, 0.0, n_in - 1)
    i0 = np.floor(src).astype(np.intp)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, src - i0


def resize_bilinear(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear resize of an (H, W) array to ``shape`` as cv2.resize(INTER_LINEAR) does."""
    image = np.asarray(image, dtype=np.float64)
    if image.ndim != 2:
        raise InputError(f"expected an (H, W) array, got shape {image.shape}")
    h_out, w_out = shape
    y0, y1, wy = _linear_taps(image.shape[0], h_out)
    x0, x1, wx = _linear_taps(image.shape[1], w_out)
    rows = image[y0] * (1.0 - wy)[:, None] + image[y1] * wy[:, None]
    return rows[:, x0] * (1.0 - wx) + rows[:, x1] * wx


def resize_nearest(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of an (H, W[, C]) array (labels keep their values)."""
    image = np.asarray(image)
    h_in, w_in = image.shape[:2]
    h_out, w_out = shape
    rows = np.minimum(((np.arange(h_out) + 0.5) * (h_in / h_out)).astype(np.intp), h_in - 1)
    cols = np.minimum(((np.arange(w_out) + 0.5) * (w_in / w_out)).astype(np.intp), w_in - 1)
    return image[rows[:, None], cols[None, :]]


def resize_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resize a bool mask; when shrinking, a target pixel is True if any source pixel in it is.

    Sparse masks (LiDAR pixels) survive shrinking this way; dense masks shrink
    as nearest neighbour would, give or take their borders.
    """
    mask = np.asarray(mask, dtype=bool)
    h_in, w_in = mask.shape
    h_out, w_out = shape
    if (h_out, w_out) == (h_in, w_in):
        return mask.copy()
    if h_out <= h_in and w_out <= w_in:
        rows, cols = np.nonzero(mask)
        out = np.zeros(shape, dtype=bool)
        r = np.minimum(((rows + 0.5) * (h_out / h_in)).astype(np.intp), h_out - 1)
        c = np.minimum(((cols + 0.5) * (w_out / w_in)).astype(np.intp), w_out - 1)
        out[r, c] = True
        return out
    return resize_nearest(mask, shape)


def rgb_to_gray(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W) uint8 luma (OpenCV's weights)."""
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
