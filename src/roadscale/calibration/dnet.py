"""DNet's scale recovery (Xue et al., "Toward Hierarchical Self-Supervised Monocular Absolute Depth
Estimation for Autonomous Driving Applications", IROS 2020): a dense geometric constraint, no road mask.

Every pixel's surface normal comes from its back-projected neighbours; pixels whose
normal is within ``max_angle_deg`` of the camera's vertical (and that lie below the
camera) are ground; each ground pixel's camera height is the distance from the camera
to its local tangent plane, |p . n|; the frame's height is their median, and the scale
is ``camera_height`` / that height. Unlike the paper's method there is no flat-road
window, no segmentation and no robust plane: the median does the rejecting.

Facts read from DNet's public code (``layers.ScaleRecovery``): normals average four
cross products of the neighbours one pixel away (left/up, right/down and both
diagonals), the ground test is |cos| > cos 5 deg against (0, 1, 0) with Y > 0, and
h = 1.65 m on KITTI. The image border (one pixel), which DNet fills by reflection, is
left out here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry.backproject import pixel_rays
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..validation import check_fields
from .frame import Frame
from .result import Calibration, Reason

__all__ = ["DNetScale", "dnet_normals"]


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / norm


def dnet_normals(points: np.ndarray, step: int = 1) -> np.ndarray:
    """(H-2s, W-2s, 3) unit normals of the interior pixels of an (H, W, 3) point map.

    The mean of the four normalised cross products of neighbour vectors ``step`` pixels away
    (left x up, right x down, and the two diagonal pairs), normalised again.
    """
    s = step
    centre = points[s:-s, s:-s]
    left, right = points[s:-s, : -2 * s], points[s:-s, 2 * s :]
    up, down = points[: -2 * s, s:-s], points[2 * s :, s:-s]
    up_left, down_left = points[: -2 * s, : -2 * s], points[2 * s :, : -2 * s]
    up_right, down_right = points[: -2 * s, 2 * s :], points[2 * s :, 2 * s :]
    pairs = ((left, up), (right, down), (up_left, down_left), (up_right, down_right))
    with np.errstate(invalid="ignore"):  # pixels without depth give NaN normals
        total = np.zeros_like(centre)
        for a, b in pairs:
            total += _unit(np.cross(a - centre, b - centre))
        return _unit(total)


#: (field, low, high, low_open, integer) of every parameter.
_FIELD_RANGES = (
    ("camera_height", 0.0, 100.0, True, False),
    ("max_angle_deg", 0.0, 90.0, True, False),
    ("step", 1, 64, False, True),
    ("min_points", 1, None, False, True),
)


@dataclass(frozen=True)
class DNetScale:
    """Scale from the median camera height of the pixels whose surface is level (DNet).

    Args:
        camera_height: h, metres (KITTI 1.65).
        max_angle_deg: a pixel is ground when its normal is within this angle of vertical (DNet: 5).
        step: the neighbour offset of the normals, pixels (DNet: 1).
        min_points: fewer ground pixels than this -> ok=False, "too_few_points".
    """

    camera_height: float = NOMINAL_CAMERA_HEIGHT
    max_angle_deg: float = 5.0
    step: int = 1
    min_points: int = 100

    name = "dnet"

    def __post_init__(self):
        check_fields(self, _FIELD_RANGES)

    def ground_heights(self, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(N,) camera heights |p . n| of the ground pixels, in the depth's unit."""
        depth = np.asarray(depth, dtype=np.float64)
        valid = np.isfinite(depth) & (depth > 0)
        points = pixel_rays(K, depth.shape) * np.where(valid, depth, np.nan)[..., None]
        normals = dnet_normals(points, self.step)
        s = self.step
        inner = points[s:-s, s:-s]
        with np.errstate(invalid="ignore"):
            level = np.abs(normals[..., 1]) > np.cos(np.radians(self.max_angle_deg))
            ground = level & (inner[..., 1] > 0)
        return np.abs(np.sum(inner[ground] * normals[ground], axis=-1))

    def estimate(self, frame: Frame) -> Calibration:
        if frame.K is None:
            return Calibration.failed(self.name, Reason.NO_ROAD_MASK)
        heights = self.ground_heights(frame.depth, frame.K)
        heights = heights[np.isfinite(heights) & (heights > 0)]
        extra: dict[str, Any] = {"num_points": int(heights.size), "camera_height": float(self.camera_height)}
        if heights.size < self.min_points:
            return Calibration.failed(self.name, Reason.TOO_FEW_POINTS, **extra)
        return Calibration(
            scale=self.camera_height / float(np.median(heights)), ok=True, method=self.name, **extra
        )
