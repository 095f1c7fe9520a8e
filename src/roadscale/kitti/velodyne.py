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
    velo = np.asarray(points, dtype=np.float64)
    index = np.flatnonzero(velo[:, 0] >= 0)
    velo = velo[index]
    homog = np.column_stack([velo[:, :3], np.ones(len(velo))])
    proj = homog @ calib.velo_to_image.T
    uv = proj[:, :2] / proj[:, 2:3]
    depth = velo[:, 0] if vel_depth else proj[:, 2]
    # Monodepth2 after KITTI's matlab code: round, then minus one.
    u = np.round(uv[:, 0]) - 1
    v = np.round(uv[:, 1]) - 1
    h, w = calib.image_size
    keep = (u >= 0) & (v >= 0) & (u < w) & (v < h)
    projected = np.column_stack([u[keep], v[keep], depth[keep]])
    return (projected, index[keep]) if return_index else projected


def depth_map_from_velodyne(
    points: np.ndarray, calib: CameraCalibration, vel_depth: bool = True
) -> np.ndarray:
    """(H, W) float64 ground-truth depth from a scan, 0 where no point landed."""
    projected = project_velodyne(points, calib, vel_depth)
    h, w = calib.image_size
    rows = projected[:, 1].astype(np.intp)
    cols = projected[:, 0].astype(np.intp)
    values = projected[:, 2]
    depth = np.zeros((h, w))
    # Sequential assignment: for repeated pixels the last point wins, as in the reference.
    depth[rows, cols] = values

    quirky = rows * (w - 1) + cols - 1
    _, first, inverse, counts = np.unique(quirky, return_index=True, return_inverse=True, return_counts=True)
    groups = np.flatnonzero(counts > 1)
    if groups.size:
        group_min = np.full(len(counts), np.inf)
        np.minimum.at(group_min, inverse, values)
        firsts = first[groups]
        depth[rows[firsts], cols[firsts]] = group_min[groups]
    depth[depth < 0] = 0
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
