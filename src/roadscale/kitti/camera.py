"""Camera intrinsics from any KITTI calibration file (raw cam_to_cam or object single file)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from .calib import image_size_of, projection_matrix, read_calib_file

__all__ = ["read_camera_intrinsics"]


def read_camera_intrinsics(
    path: str | os.PathLike, cam: int = 2
) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(K, image size or None) of KITTI camera ``cam`` from ``calib_cam_to_cam.txt`` or ``calib/XXXXXX.txt``.

    The raw layout's file stores the rectified image size (S_rect_0X); the
    object layout's does not (None: take the image's own size).
    """
    path = Path(path)
    if cam not in (0, 1, 2, 3):
        raise InputError(f"KITTI camera index must be 0-3, got {cam}")
    data = read_calib_file(path)
    if f"P_rect_0{cam}" in data:
        P = projection_matrix(data, f"P_rect_0{cam}", path)
        size = image_size_of(data, f"S_rect_0{cam}", path) if f"S_rect_0{cam}" in data else None
        return P[:, :3].copy(), size
    if f"P{cam}" in data:
        return projection_matrix(data, f"P{cam}", path)[:, :3].copy(), None
    raise InputError(f"{path}: no P_rect_0{cam} or P{cam}: this calibration has no camera {cam}")
