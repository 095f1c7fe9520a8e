"""Velodyne scans to ground-truth depth maps, exactly as Monodepth2's ``generate_depth_map``.

The rule (kitti_utils.py of Monodepth2, itself after KITTI's devkit):
project the Velodyne points with x >= 0 through P_rect R_rect T_velo_to_cam;
the stored depth is the Velodyne forward range x (``vel_depth=True``, what
``export_gt_depth.py`` uses) or the projective camera depth; the pixel is
round(u) - 1, round(v) - 1; points outside the image are dropped; every point
is written in order (a later point overwrites an earlier one at the same
pixel); then, for every group of points sharing the linear index
``row * (W - 1) + col - 1`` (a quirk: (r, W-1) and (r+1, 0) share one), the
pixel of the group's first point gets the group's minimum depth; negative
depths become 0. This module does the same without Python loops.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io import InputError
from .calib import CameraCalibration, load_object_calibration, load_raw_calibration

__all__ = [
    "load_velodyne_points",
    "project_velodyne",
    "depth_map_from_velodyne",
    "generate_depth_map",
    "generate_depth_map_object",
]


def load_velodyne_points(path: str | os.PathLike) -> np.ndarray:
    """(N, 4) float32 x, y, z, reflectance of a KITTI ``.bin`` scan (x forward, y left, z up)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: Velodyne scan not found")
    size = path.stat().st_size
    if size % 16 != 0:
        raise InputError(
            f"{path}: truncated Velodyne scan ({size} bytes is not a multiple of 16 = 4 float32)"
        )
    return np.fromfile(path, dtype=np.float32).reshape(-1, 4)


def project_velodyne(
    points: np.ndarray, calib: CameraCalibration, vel_depth: bool = True, return_index: bool = False
):
    """(M, 3) u, v (0-based pixel after the round-minus-one rule) and depth of the kept points.

    Kept: x >= 0 and inside the image, in the scan's order. With ``return_index``
    also returns the (M,) indices of the kept points in ``points``.
    """
    u, v, depth, index = _project(points, calib, vel_depth)
    projected = np.column_stack([u, v, depth])
    return (projected, index()) if return_index else projected


def _project(points: np.ndarray, calib: CameraCalibration, vel_depth: bool):
    """u, v, depth of the kept points (``project_velodyne``) and a function giving their indices."""
    points = np.asarray(points)
    ahead = points[:, 0] >= 0
    # Homogeneous float64 points (the reference's precision) of the kept rows; np.compress copies
    # whole rows, several times faster than fancy indexing here.
    homog = np.compress(ahead, points, axis=0).astype(np.float64)
    homog[:, 3] = 1.0
    proj = calib.velo_to_image @ homog.T  # (3, M), the reference's np.dot(P, velo.T)
    depth = homog[:, 0] if vel_depth else proj[2]
    # Monodepth2 after KITTI's matlab code: round, then minus one.
    u = np.round(proj[0] / proj[2]) - 1
    v = np.round(proj[1] / proj[2]) - 1
    h, w = calib.image_size
    keep = (u >= 0) & (v >= 0) & (u < w) & (v < h)
    return u[keep], v[keep], depth[keep], lambda: np.flatnonzero(ahead)[keep]


def depth_map_from_velodyne(
    points: np.ndarray, calib: CameraCalibration, vel_depth: bool = True
) -> np.ndarray:
    """(H, W) float64 ground-truth depth from a scan, 0 where no point landed."""
    u, v, projected_depth, _ = _project(points, calib, vel_depth)
    h, w = calib.image_size
    rows = v.astype(np.intp)
    cols = u.astype(np.intp)
    # The reference zeroes negative depths at the end; zeroing the values first gives the same map
    # (a group's minimum of zeroed values is its zeroed minimum) without a pass over every pixel.
    values = np.maximum(projected_depth, 0.0)
    depth = np.zeros((h, w))
    # Sequential assignment: for repeated pixels the last point wins, as in the reference.
    depth[rows, cols] = values

    quirky = rows * (w - 1) + cols - 1
    order = np.argsort(quirky, kind="stable")  # stable: a group's first entry is its first point
    sorted_keys = quirky[order]
    starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    sizes = np.diff(np.r_[starts, len(order)])
    shared = sizes > 1
    if shared.any():
        group_min = np.minimum.reduceat(values[order], starts)[shared]
        firsts = order[starts[shared]]
        depth[rows[firsts], cols[firsts]] = group_min
    return depth


def generate_depth_map(
    calib_dir: str | os.PathLike,
    velo_path: str | os.PathLike,
    cam: int = 2,
    vel_depth: bool = True,
) -> np.ndarray:
    """Ground truth of a KITTI raw frame (the date folder holding the calibration, the scan's .bin).

    Returns the (H, W) float64 depth in metres, H, W from S_rect_0{cam} (375x1242 on 2011_09_26).
    """
    calib = load_raw_calibration(calib_dir, cam)
    return depth_map_from_velodyne(load_velodyne_points(velo_path), calib, vel_depth)


def generate_depth_map_object(
    calib_path: str | os.PathLike,
    velo_path: str | os.PathLike,
    image_size: tuple[int, int],
    cam: int = 2,
    vel_depth: bool = True,
) -> np.ndarray:
    """The same rule for an object-benchmark frame (single calibration file, its image's size)."""
    calib = load_object_calibration(calib_path, image_size, cam)
    return depth_map_from_velodyne(load_velodyne_points(velo_path), calib, vel_depth)
