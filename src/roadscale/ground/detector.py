"""A segmentation-free road source: pixels whose surface, seen in the depth map itself, is level.

After DNet (Xue et al. 2020): a road is where the predicted surface normal
is close to the expected road normal, near the car. Normals come from the
back-projected depth by central differences over a stencil; they do not depend
on the depth's unknown scale, so the detector runs on raw network output
before calibration. Candidates are restricted to the paper's flat-road window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.backproject import pixel_rays
from ..geometry.orientation import normal_from_pitch_roll
from ..geometry.road_prior import RoadWindow
from ..nominal import (
    CAMERA_HEIGHT_RANGE,
    MOUNTING_LIMIT_DEG,
    NOMINAL_CAMERA_HEIGHT,
    ROAD_MAX_DISTANCE,
    ROAD_MAX_LATERAL,
)
from ..validation import check_fields

__all__ = ["GroundDetector", "surface_normals"]


def _box_mean(values: np.ndarray, radius: int) -> np.ndarray:
    """Mean over a (2r+1)^2 window (edge-clamped), per channel, via cumulative sums."""
    if radius <= 0:
        return values
    pad = np.pad(values, ((radius + 1, radius), (radius + 1, radius), (0, 0)), mode="edge")
    c = pad.cumsum(0).cumsum(1)
    k = 2 * radius + 1
    total = c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
    return total / (k * k)


def surface_normals(depth: np.ndarray, K: np.ndarray, stencil: int = 2, smooth: int = 1) -> np.ndarray:
    """(H, W, 3) unit surface normals of a depth map, oriented towards the camera's down side.

    Args:
        depth: (H, W) depth, any unit; invalid pixels give NaN normals.
        K: (3, 3) intrinsics of the map.
        stencil: central differences over +-stencil pixels (larger = smoother).
        smooth: box-filter radius applied to the points first.
    """
    depth = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0)
    points = pixel_rays(K, depth.shape) * np.where(valid, depth, np.nan)[..., None]
    points = _box_mean(points, smooth)
    s = stencil
    du = np.full_like(points, np.nan)
    dv = np.full_like(points, np.nan)
    du[:, s:-s] = points[:, 2 * s :] - points[:, : -2 * s]
    dv[s:-s] = points[2 * s :] - points[: -2 * s]
    normals = np.cross(du, dv)  # (right) x (down the image): points towards +Y on a road
    norm = np.linalg.norm(normals, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = normals / norm
    flip = normals[..., 1] < 0
    normals[flip] *= -1
    return normals


#: (field, low, high, low_open, integer) of every parameter.
_FIELD_RANGES = (
    ("max_angle_deg", 0.0, 90.0, True, False),
    ("expected_pitch_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, False, False),
    ("expected_roll_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, False, False),
    ("camera_height", *CAMERA_HEIGHT_RANGE, False, False),
    ("max_distance", 0.0, None, True, False),
    ("max_lateral", 0.0, None, True, False),
    ("stencil", 1, 64, False, True),
    ("smooth", 0, 64, False, True),
)


@dataclass(frozen=True)
class GroundDetector:
    """Road pixels from the depth map: level surfaces inside the flat-road window.

    Args:
        max_angle_deg: a pixel is road when its normal is within this angle of
            the expected road normal.
        expected_pitch_deg, expected_roll_deg: the camera's nominal mounting
            relative to the road (0, 0 for a level camera, as KITTI's).
        camera_height, max_distance, max_lateral: the flat-road window.
        stencil, smooth: normal estimation (see ``surface_normals``).
    """

    max_angle_deg: float = 8.0
    expected_pitch_deg: float = 0.0
    expected_roll_deg: float = 0.0
    camera_height: float = NOMINAL_CAMERA_HEIGHT
    max_distance: float = ROAD_MAX_DISTANCE
    max_lateral: float = ROAD_MAX_LATERAL
    stencil: int = 2
    smooth: int = 2

    name = "ground"

    def __post_init__(self):
        check_fields(self, _FIELD_RANGES)

    def road_mask(self, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(H, W) bool road pixels of a (relative) depth map with intrinsics K."""
        depth = np.asarray(depth, dtype=np.float64)
        if depth.ndim != 2 or min(depth.shape) <= 2 * (self.stencil + self.smooth):
            raise InputError(
                f"depth must be an (H, W) map larger than {2 * (self.stencil + self.smooth)} pixels a side "
                f"for stencil {self.stencil} and smooth {self.smooth}, got shape {depth.shape}"
            )
        window = RoadWindow(
            self.camera_height,
            self.max_distance,
            self.max_lateral,
            self.expected_pitch_deg,
            self.expected_roll_deg,
        ).mask(K, depth.shape)
        normals = surface_normals(depth, K, self.stencil, self.smooth)
        expected = normal_from_pitch_roll(self.expected_pitch_deg, self.expected_roll_deg)
        with np.errstate(invalid="ignore"):
            level = normals @ expected >= np.cos(np.radians(self.max_angle_deg))
        return window & level
