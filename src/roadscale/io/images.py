"""Reading and writing depth maps, disparities and masks as files.

- depth/disparity: ``.npy`` (float, (H, W)), or a KITTI-style 16-bit PNG
  holding metres x 256 (0 = no value).
- masks: PNG, any non-zero pixel is True (or a label image with a class id).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from .atomic import write_bytes

__all__ = [
    "InputError",
    "read_depth_file",
    "read_mask_png",
    "read_rgb",
    "write_depth_png16",
    "write_png",
    "depth_from_disparity",
    "colorize",
]

KITTI_PNG_DEPTH_SCALE = 256.0


class InputError(ValueError):
    """A user-supplied file or value is unusable; the message says which and why."""


def read_rgb(path: str | os.PathLike) -> np.ndarray:
    """(H, W, 3) uint8 RGB image; InputError if the file is missing or not an image."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such image file")
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: not a readable image ({exc.__class__.__name__})") from None


def read_depth_file(path: str | os.PathLike, kind: str) -> np.ndarray:
    """(H, W) float64 array from .npy or a 16-bit PNG.

    ``kind`` says what the file holds and must be given: "depth" (returned
    as is; PNGs are divided by 256) or "disparity" (returned as is; the
    caller converts, see ``depth_from_disparity``).
    """
    if kind not in ("depth", "disparity"):
        raise InputError(f"say whether {path} holds 'depth' or 'disparity' (got {kind!r})")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"{path}: not a readable .npy array ({exc})") from None
        array = np.squeeze(array)
        if array.ndim != 2:
            raise InputError(f"{path}: expected an (H, W) map, got shape {array.shape}")
        return array.astype(np.float64)
    if suffix == ".png":
        try:
            with Image.open(path) as im:
                array = np.asarray(im)
        except (UnidentifiedImageError, OSError):
            raise InputError(f"{path}: not a readable PNG") from None
        if array.dtype != np.uint16 and array.dtype != np.int32:
            raise InputError(f"{path}: expected a 16-bit PNG (KITTI depth, metres x 256), got {array.dtype}")
        return array.astype(np.float64) / KITTI_PNG_DEPTH_SCALE
    raise InputError(f"{path}: unsupported depth file type {suffix!r} (use .npy or 16-bit .png)")


def depth_from_disparity(disparity: np.ndarray) -> np.ndarray:
    """1 / disparity where disparity > 0, else 0 (no depth)."""
    disparity = np.asarray(disparity, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(disparity) & (disparity > 0), 1.0 / disparity, 0.0)


def read_mask_png(path: str | os.PathLike, road_class: int | None = None) -> np.ndarray:
    """(H, W) bool mask: non-zero pixels, or pixels equal to ``road_class`` in a label image."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such mask file")
    try:
        with Image.open(path) as im:
            array = np.asarray(im)
    except (UnidentifiedImageError, OSError):
        raise InputError(f"{path}: not a readable image") from None
    if array.ndim == 3:
        array = array[..., 0]
    if road_class is None:
        return array != 0
    return array == road_class


def _png_bytes(image: Image.Image) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def write_png(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write a uint8 (H, W) / (H, W, 3) or bool array as PNG, atomically."""
    array = np.asarray(array)
    if array.dtype == bool:
        array = array.astype(np.uint8) * 255
    write_bytes(path, _png_bytes(Image.fromarray(array)))


def write_depth_png16(path: str | os.PathLike, depth: np.ndarray) -> None:
    """KITTI-style 16-bit PNG: round(metres x 256), 0 where no depth; clipped at 255.99 m."""
    depth = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0)
    values = np.zeros(depth.shape, dtype=np.uint16)
    values[valid] = np.clip(np.round(depth[valid] * KITTI_PNG_DEPTH_SCALE), 1, 65535)
    write_bytes(path, _png_bytes(Image.fromarray(values)))


def colorize(values: np.ndarray, vmin: float | None = None, vmax: float | None = None, cmap: str = "magma"):
    """(H, W) values -> (H, W, 3) uint8 through a matplotlib colour map (NaN -> black).

    Defaults: vmin the 1st and vmax the 95th percentile of the finite values,
    as Monodepth2 shows inverse depth.
    """
    from matplotlib import colormaps

    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    if not finite.any():
        return np.zeros(values.shape + (3,), dtype=np.uint8)
    lo = np.percentile(values[finite], 1) if vmin is None else vmin
    hi = np.percentile(values[finite], 95) if vmax is None else vmax
    scaled = np.clip((values - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    rgb = colormaps[cmap](np.where(finite, scaled, 0.0))[..., :3]
    rgb[~finite] = 0.0
    return (rgb * 255).astype(np.uint8)
