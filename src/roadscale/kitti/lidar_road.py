"""The road as the LiDAR sees it: a ground plane fitted to Velodyne points, and its pixels.

Used as an oracle road mask (the paper's method with perfect segmentation),
to measure road segmentations (recall on LiDAR ground pixels, false road on
LiDAR obstacle pixels), and to get each frame's true camera-to-road distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.road_prior import flat_road_window
from ..nominal import NOMINAL_CAMERA_HEIGHT, ROAD_MAX_DISTANCE, ROAD_MAX_LATERAL
from ..plane import PlaneFit, fit_plane
from .calib import CameraCalibration
from .velodyne import project_velodyne

__all__ = ["LidarGround", "lidar_ground", "velodyne_to_camera"]


def velodyne_to_camera(points: np.ndarray, calib: CameraCalibration) -> np.ndarray:
    """(N, 3) Velodyne points in the rectified frame of ``calib``'s camera (X right, Y down, Z forward)."""
    homog = np.column_stack([np.asarray(points, dtype=np.float64)[:, :3], np.ones(len(points))])
    return (homog @ calib.velo_to_rect_camera.T)[:, :3]


@dataclass(frozen=True)
class LidarGround:
    """LiDAR ground of one frame.

    Attributes:
        plane: ground plane in the camera frame (metres); ``plane.offset`` is
            the camera's height above the road for this frame.
        ground_mask: (H, W) bool pixels of LiDAR points within ``ground_tolerance`` of the plane.
        obstacle_mask: (H, W) bool pixels of points more than ``obstacle_height`` above it.
        window_mask: (H, W) bool ground pixels inside the paper's flat-road window
            (|X| < max_lateral, Z < max_distance for a level road at ``camera_height``).
        window_plane: a plane fitted to those ground points alone (None if fewer than 3): the
            road the paper's window sees, for comparing with the road method frame by frame.
    """

    plane: PlaneFit
    ground_mask: np.ndarray
    obstacle_mask: np.ndarray
    window_mask: np.ndarray
    window_plane: PlaneFit | None

    @property
    def camera_height(self) -> float:
        return float(self.plane.offset)


def lidar_ground(
    points: np.ndarray,
    calib: CameraCalibration,
    max_distance: float = ROAD_MAX_DISTANCE,
    max_lateral: float = ROAD_MAX_LATERAL,
    ground_tolerance: float = 0.10,
    obstacle_height: float = 0.5,
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    seed: int = 0,
) -> LidarGround:
    """Fit the ground to the Velodyne points ahead (LMedS) and rasterise ground and obstacles.

    The plane is fitted to the points 2-40 m ahead, within 10 m laterally and
    more than 1 m below the camera, where the road dominates; pixels follow
    the ground-truth rule (round minus one), so they line up with the depth map.
    """
    cam = velodyne_to_camera(points, calib)
    near = (cam[:, 2] > 2.0) & (cam[:, 2] < 40.0) & (np.abs(cam[:, 0]) < 10.0) & (cam[:, 1] > 1.0)
    plane = fit_plane(cam[near], rng=seed)
    projected, index = project_velodyne(points, calib, vel_depth=True, return_index=True)
    cam_kept = cam[index]
    distance = plane.signed_distance(cam_kept)  # > 0 below the plane, < 0 above
    rows = projected[:, 1].astype(np.intp)
    cols = projected[:, 0].astype(np.intp)
    shape = calib.image_size
    ground = np.abs(distance) < ground_tolerance
    # The paper's window, on the pixels (flat-road prior from K and h): the same rule the road
    # method applies, so that both see the same stretch of road.
    window = flat_road_window(calib.K, shape, camera_height, max_distance, max_lateral)
    in_window = ground & window[rows, cols]
    masks = []
    for keep in (ground, -distance > obstacle_height, in_window):
        mask = np.zeros(shape, dtype=bool)
        mask[rows[keep], cols[keep]] = True
        masks.append(mask)
    window_plane = fit_plane(cam_kept[in_window], rng=seed) if in_window.sum() >= 3 else None
    return LidarGround(
        plane=plane,
        ground_mask=masks[0],
        obstacle_mask=masks[1],
        window_mask=masks[2],
        window_plane=window_plane,
    )
