"""The flat-road prior: where each pixel's ray meets a level road at camera height h.

This is how the paper selects candidate road pixels without using the
predicted depth: from K and h alone, every pixel below the horizon has a
position (X, Z) on a flat road Y = h (Y points down), and only pixels with
|X| < max_lateral and Z < max_distance are used for the plane fit.

A camera mounted pitched or rolled (``pitch_deg``, ``roll_deg``: README signs) sees
the road as the plane n . p = h with n = normal_from_pitch_roll(pitch, roll); a pixel's
(X, Z) are then measured along the road (X across it, Z along the camera's heading
projected onto it), so the window covers the same patch of road whatever the mounting.
At pitch = roll = 0 the formulas are the level ones, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..nominal import (
    CAMERA_HEIGHT_RANGE,
    MOUNTING_LIMIT_DEG,
    NOMINAL_CAMERA_HEIGHT,
    ROAD_MAX_DISTANCE,
    ROAD_MAX_LATERAL,
)
from ..validation import check_number
from .backproject import normalized_coordinates, pixel_rays
from .intrinsics import as_intrinsics
from .orientation import normal_from_pitch_roll

__all__ = [
    "RoadWindow",
    "flat_road_xz",
    "flat_road_window",
    "flat_road_depth",
    "level_road_scale",
    "road_axes",
]


def _check_height(camera_height: float) -> float:
    h = float(camera_height)
    if not np.isfinite(h) or h <= 0:
        raise InputError(f"camera height must be a positive number of metres, got {camera_height}")
    return h


def _check_window(camera_height: float, max_distance: float, max_lateral: float) -> float:
    """The checked camera height of a window whose distance and width must be > 0."""
    h = _check_height(camera_height)
    if not (max_distance > 0 and max_lateral > 0):
        raise InputError(f"max_distance and max_lateral must be > 0, got {max_distance}, {max_lateral}")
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


def road_axes(pitch_deg: float, roll_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, down, forward) unit axes (3,) of the road under a mounted camera, in camera coordinates.

    down is the road's normal; forward the camera's Z projected onto the road; right = down x forward.
    """
    down = normal_from_pitch_roll(pitch_deg, roll_deg)
    forward = np.array([0.0, 0.0, 1.0]) - down[2] * down
    forward /= np.linalg.norm(forward)
    return np.cross(down, forward), down, forward


def _mounted_xz(x: np.ndarray, y: np.ndarray, h: float, pitch_deg: float, roll_deg: float):
    """(X, Z along the road, camera Z) where rays (x, y, 1) meet the mounted camera's road; NaN above it."""
    right, down, forward = road_axes(pitch_deg, roll_deg)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where((along := x * down[0] + y * down[1] + down[2]) > 0, h / along, np.nan)
    lateral = t * (x * right[0] + y * right[1] + right[2])
    ahead = t * (x * forward[0] + y * forward[1] + forward[2])
    return lateral, ahead, t


def flat_road_window(
    K: np.ndarray,
    shape: tuple[int, int],
    camera_height: float,
    max_distance: float = ROAD_MAX_DISTANCE,
    max_lateral: float = ROAD_MAX_LATERAL,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> np.ndarray:
    """(H, W) bool: pixels whose flat-road position has |X| < max_lateral and Z < max_distance.

    Computed separably, without the (H, W, 2) positions: a ray (x, y, 1) meets
    the road Y = h at Z = h / y and X = x h / y, so Z < D <=> y > h / D and
    |X| < L <=> |x| < L y / h (pixels at or above the horizon, y <= 0, fail both).
    """
    h = _check_window(camera_height, max_distance, max_lateral)
    K = as_intrinsics(K)
    rows, cols = shape
    x, y = normalized_coordinates(K, np.arange(cols)[None, :], np.arange(rows)[:, None])
    if pitch_deg or roll_deg:
        lateral, ahead, _ = _mounted_xz(x + 0.0 * y, y + 0.0 * x, h, pitch_deg, roll_deg)
        with np.errstate(invalid="ignore"):
            return (ahead < max_distance) & (np.abs(lateral) < max_lateral)
    near = y > h / max_distance
    return near & (np.abs(x) < (max_lateral / h) * y)


def flat_road_depth(K: np.ndarray, shape: tuple[int, int], camera_height: float) -> np.ndarray:
    """(H, W) depth (camera Z, metres) of a level road at ``camera_height``; NaN at/above the horizon."""
    return flat_road_xz(K, shape, camera_height)[..., 1]


def flat_road_window_indices(
    K: np.ndarray,
    shape: tuple[int, int],
    camera_height: float,
    max_distance: float = ROAD_MAX_DISTANCE,
    max_lateral: float = ROAD_MAX_LATERAL,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> np.ndarray:
    """Ascending row-major indices of ``flat_road_window``'s pixels, the same set.

    For a level camera without skew each row's window is one run of columns: |x| < (L / h) y
    with |x| falling then rising along the row, so a binary search on the row's |x| values
    finds the run with the very comparisons the mask makes, without a pass over every pixel.
    """
    K = as_intrinsics(K)
    if pitch_deg or roll_deg or K[0, 1] != 0.0:
        return np.flatnonzero(
            flat_road_window(K, shape, camera_height, max_distance, max_lateral, pitch_deg, roll_deg)
        )
    h = _check_window(camera_height, max_distance, max_lateral)
    rows, cols = shape
    x, y = normalized_coordinates(K, np.arange(cols), np.arange(rows))
    near = y > h / max_distance
    bound = (max_lateral / h) * y[near]  # the mask's right-hand side, row by row
    magnitude = np.abs(x)
    split = int(np.searchsorted(x, 0.0, side="left"))  # x < 0 left of it, x >= 0 from it on
    left = magnitude[:split][::-1]  # non-decreasing once reversed
    right = magnitude[split:]  # non-decreasing
    first = split - np.searchsorted(left, bound, side="left")  # |x| < bound: strict, as the mask
    last = split + np.searchsorted(right, bound, side="left")
    starts = np.flatnonzero(near) * cols + first
    lengths = last - first
    # Concatenated ranges start_i + (0 .. length_i - 1), without a Python loop.
    offsets = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    return np.repeat(starts, lengths) + offsets


@lru_cache(maxsize=16)
def _cached_indices(
    K_bytes: bytes,
    shape: tuple[int, int],
    camera_height,
    max_distance,
    max_lateral,
    pitch_deg=0.0,
    roll_deg=0.0,
):
    # A video has one K: the window is computed once per camera, not once per frame.
    K = np.frombuffer(K_bytes, dtype=np.float64).reshape(3, 3)
    indices = flat_road_window_indices(
        K, shape, camera_height, max_distance, max_lateral, pitch_deg, roll_deg
    )
    indices.setflags(write=False)
    return indices


@lru_cache(maxsize=16)
def _cached_window(K_bytes: bytes, shape: tuple[int, int], *window):
    mask = np.zeros(shape[0] * shape[1], dtype=bool)
    mask[_cached_indices(K_bytes, shape, *window)] = True
    mask = mask.reshape(shape)
    mask.setflags(write=False)
    return mask


@dataclass(frozen=True)
class RoadWindow:
    """The paper's flat-road window: pixels whose level-road position has |X| < max_lateral, Z < max_distance.

    The one home of the window's three numbers: the calibrator, the fixed-plane baseline,
    the ground detector and the evaluation all take one.

    Args:
        camera_height: h > 0, metres from the camera to the road.
        max_distance: Z limit, metres (paper: 30).
        max_lateral: |X| limit, metres (paper: 3).
        pitch_deg, roll_deg: the camera's nominal mounting to the road (0: level, as KITTI's).
    """

    camera_height: float = NOMINAL_CAMERA_HEIGHT
    max_distance: float = ROAD_MAX_DISTANCE
    max_lateral: float = ROAD_MAX_LATERAL
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self):
        object.__setattr__(
            self, "camera_height", check_number("camera_height", self.camera_height, *CAMERA_HEIGHT_RANGE)
        )
        object.__setattr__(
            self, "max_distance", check_number("max_distance", self.max_distance, 0, low_open=True)
        )
        object.__setattr__(
            self, "max_lateral", check_number("max_lateral", self.max_lateral, 0, low_open=True)
        )
        for name in ("pitch_deg", "roll_deg"):
            object.__setattr__(
                self, name, check_number(name, getattr(self, name), -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG)
            )

    def mask(self, K: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) bool window of a grid with intrinsics K (read-only; cached per camera)."""
        return _cached_window(*self._key(K, shape))

    def indices(self, K: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """Ascending row-major indices of the window's pixels (read-only; cached per camera)."""
        return _cached_indices(*self._key(K, shape))

    def _key(self, K: np.ndarray, shape: tuple[int, int]) -> tuple:
        window = (self.camera_height, self.max_distance, self.max_lateral, self.pitch_deg, self.roll_deg)
        return (as_intrinsics(K).tobytes(), tuple(shape), *window)

    def road_indices(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(N,) ascending row-major indices of ``road_pixels`` (the same pixels, without a full-grid pass)."""
        indices = self.indices(K, depth.shape)
        indices = indices[road_mask.ravel()[indices]]
        values = depth.ravel()[indices]
        with np.errstate(invalid="ignore"):
            return indices[np.isfinite(values) & (values > 0)]

    def road_pixels(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(H, W) bool: road pixels inside the window with a valid depth (finite, > 0)."""
        selected = self.mask(K, depth.shape) & road_mask
        values = depth[selected]
        with np.errstate(invalid="ignore"):
            selected[selected] = np.isfinite(values) & (values > 0)
        return selected


def level_road_scale(
    rows: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    camera_height: float,
    cols: np.ndarray | None = None,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    depth_median: float | None = None,
) -> float:
    """The scale that puts pixels on a level road at ``camera_height``: the paper's row (c).

    A level road Y = h puts every pixel of image row v at depth Z = h fy / (v - cy); the scale
    is median(Z) / median(predicted depth) over the pixels. A mounted camera's road (``pitch_deg``,
    ``roll_deg``) puts pixel (u, v) at Z = h / (n . ray): ``cols`` are then needed.

    Args:
        rows: (N,) image rows v of the pixels (below the horizon).
        depth: (N,) their predicted depth, any unit.
        K: (3, 3) intrinsics of the depth's grid.
        camera_height: h, metres.
        cols: (N,) image columns u (for a mounted camera).
        depth_median: ``np.median(depth)`` when the caller has it already.
    """
    if depth_median is None:
        depth_median = float(np.median(depth))
    K = as_intrinsics(K)
    if pitch_deg or roll_deg:
        if cols is None:
            raise InputError("a pitched or rolled camera's level-road scale needs the pixels' columns")
        x, y = normalized_coordinates(
            K, np.asarray(cols, dtype=np.float64), np.asarray(rows, dtype=np.float64)
        )
        flat_depth = _mounted_xz(x, y, camera_height, pitch_deg, roll_deg)[2]
        return float(np.nanmedian(flat_depth) / depth_median)
    flat_depth = camera_height * K[1, 1] / (rows - K[1, 2])
    return float(np.median(flat_depth) / depth_median)
