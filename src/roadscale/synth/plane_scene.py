"""A small analytic road scene with exact depth: a tilted road plane, a wall and boxes.

Used by the tests, the benchmarks and ``roadscale calibrate --example``; the
full synthetic driving world lives beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.backproject import pixel_rays
from ..geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED, intrinsics_from_normalized
from ..geometry.orientation import normal_from_pitch_roll
from ..nominal import NOMINAL_CAMERA_HEIGHT

__all__ = ["PlaneScene", "plane_scene"]


@dataclass(frozen=True)
class PlaneScene:
    """Exact metric depth of a road scene and what is true about it.

    Attributes:
        depth: (H, W) metric depth (camera Z, metres); 0 for sky.
        road_mask: (H, W) bool road pixels (the road plane is visible there).
        K: (3, 3) pixel intrinsics.
        normal: (3,) the road plane's unit normal, pointing down.
        camera_height: distance from the camera to the road plane, metres.
        pitch_deg, roll_deg: the camera's orientation to the road.
    """

    depth: np.ndarray
    road_mask: np.ndarray
    K: np.ndarray
    normal: np.ndarray
    camera_height: float
    pitch_deg: float
    roll_deg: float


def _plane_depth(rays: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Z at which each ray (x, y, 1) meets n . p = d; inf where it never does (ahead)."""
    denom = rays @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        z = offset / denom
    return np.where(denom > 1e-9, z, np.inf)


def plane_scene(
    shape: tuple[int, int] = (192, 640),
    K: np.ndarray | None = None,
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    road_half_width: float = 5.0,
    num_boxes: int = 4,
    seed: int = 0,
) -> PlaneScene:
    """Render a road plane with walls beyond its edges and a few boxes (parked cars) on it.

    Args:
        shape: (H, W) of the depth map.
        K: pixel intrinsics; default Monodepth2's KITTI intrinsics at ``shape``.
        camera_height: metres from the camera to the road.
        pitch_deg, roll_deg: camera orientation to the road (signs as in
            ``roadscale.geometry.orientation``).
        road_half_width: the road extends this far left and right of the
            camera (measured in the road plane); walls stand beyond.
        num_boxes: boxes 1.5 m tall standing on the road ahead.
        seed: placement of the boxes.
    """
    if K is None:
        K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, shape)
    with np.errstate(invalid="ignore"):
        return _render(shape, K, camera_height, pitch_deg, roll_deg, road_half_width, num_boxes, seed)


def _render(shape, K, camera_height, pitch_deg, roll_deg, road_half_width, num_boxes, seed):
    rng = np.random.default_rng(seed)
    normal = normal_from_pitch_roll(pitch_deg, roll_deg)
    rays = pixel_rays(K, shape)

    # Road frame: "down" is the normal; "right" and "forward" span the road plane.
    forward = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    forward /= np.linalg.norm(forward)
    right = np.cross(normal, forward)

    road_z = _plane_depth(rays, normal, camera_height)
    hit = rays * road_z[..., None]
    lateral = np.where(np.isfinite(road_z), hit @ right, np.inf)
    on_road = np.isfinite(road_z) & (np.abs(lateral) <= road_half_width)

    depth = np.where(on_road, road_z, np.inf)
    # Walls: vertical planes (normal = +-right) at the road's edges, 6 m tall.
    for side in (-1.0, 1.0):
        n_wall = side * right
        wall_z = _plane_depth(rays, n_wall, road_half_width)
        pts = rays * wall_z[..., None]
        height_above_road = camera_height - pts @ normal
        visible = np.isfinite(wall_z) & (height_above_road > -0.01) & (height_above_road < 6.0)
        depth = np.where(visible & (wall_z < depth), wall_z, depth)

    road_mask = on_road & (depth == road_z)
    # Boxes: front faces facing the camera, 1.5 m tall, 1.8 m wide.
    for _ in range(num_boxes):
        ahead = rng.uniform(8.0, 35.0)
        side = rng.uniform(-road_half_width + 1.0, road_half_width - 1.0)
        face_offset = ahead  # plane forward . p = ahead
        face_z = _plane_depth(rays, forward, face_offset)
        pts = rays * face_z[..., None]
        height = camera_height - pts @ normal
        across = pts @ right
        inside = np.isfinite(face_z) & (height > 0) & (height < 1.5) & (np.abs(across - side) < 0.9)
        closer = inside & (face_z < depth)
        depth = np.where(closer, face_z, depth)
        road_mask &= ~closer
    depth = np.where(np.isfinite(depth), depth, 0.0)
    return PlaneScene(
        depth=depth,
        road_mask=road_mask & (depth > 0),
        K=np.asarray(K, dtype=np.float64),
        normal=normal,
        camera_height=float(camera_height),
        pitch_deg=float(pitch_deg),
        roll_deg=float(roll_deg),
    )
