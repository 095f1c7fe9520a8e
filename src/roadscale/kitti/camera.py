"""Camera intrinsics from any KITTI calibration file (raw cam_to_cam or object single file)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io import InputError
from .calib import read_calib_file

__all__ = ["read_camera_intrinsics"]


def read_camera_intrinsics(
    path: str | os.PathLike, cam: int = 2
) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(K, image size or None) of KITTI camera ``cam`` from ``calib_cam_to_cam.txt`` or ``calib/XXXXXX.txt``.

    The raw layout's file stores the rectified image size (S_rect_0X); the
    object layout's does not (None: take the image's own size).
    """
    path = Path(path)
    data = read_calib_file(path)
    if f"P_rect_0{cam}" in data:
        P = np.asarray(data[f"P_rect_0{cam}"], dtype=np.float64).reshape(3, 4)
        size = data.get(f"S_rect_0{cam}")
        return P[:, :3].copy(), (int(size[1]), int(size[0])) if size is not None else None
    if f"P{cam}" in data:
        return np.asarray(data[f"P{cam}"], dtype=np.float64).reshape(3, 4)[:, :3].copy(), None
    raise InputError(f"{path}: no P_rect_0{cam} or P{cam}: this calibration has no camera {cam}")
