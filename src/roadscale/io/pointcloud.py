"""Coloured metric point clouds as binary PLY (written with ``plyfile``, atomically)."""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from ..geometry.backproject import normalized_coordinates
from .atomic import atomic_open

# plyfile imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["depth_to_points", "write_ply", "read_ply"]


def depth_to_points(
    depth: np.ndarray, K: np.ndarray, rgb: np.ndarray, max_depth: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) float32 camera-frame points in metres and (N, 3) uint8 colours of the valid pixels.

    ``depth``: (h, w) metres (0, negative, NaN or over ``max_depth``: no point); ``K`` its
    intrinsics; ``rgb`` (h, w, 3) uint8 of the same grid.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if rgb.shape[:2] != depth.shape:
        raise InputError(f"colours {rgb.shape[:2]} and depth {depth.shape} must be on one grid")
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0) & (depth <= max_depth))
    x, y = normalized_coordinates(np.asarray(K, dtype=np.float64), u.astype(np.float64), v.astype(np.float64))
    z = depth[v, u]
    points = np.stack([x * z, y * z, z], axis=1).astype(np.float32)
    return points, np.ascontiguousarray(rgb[v, u], dtype=np.uint8)


def write_ply(path: str | os.PathLike, points: np.ndarray, colours: np.ndarray) -> None:
    """Binary little-endian PLY with vertex x, y, z (float32, metres) and red, green, blue (uint8)."""
    from plyfile import PlyData, PlyElement

    points = np.asarray(points, dtype=np.float32)
    colours = np.asarray(colours, dtype=np.uint8)
    if points.ndim != 2 or points.shape[1] != 3 or colours.shape != points.shape:
        raise InputError(f"points and colours must both be (N, 3), got {points.shape} and {colours.shape}")
    vertex = np.empty(
        len(points),
        dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")],
    )
    for i, name in enumerate("xyz"):
        vertex[name] = points[:, i]
    for i, name in enumerate(("red", "green", "blue")):
        vertex[name] = colours[:, i]
    comment = "roadscale metric point cloud; camera frame X right, Y down, Z forward, metres"
    data = PlyData([PlyElement.describe(vertex, "vertex")], byte_order="<", comments=[comment])
    with atomic_open(path, "wb", durable=False) as f:
        data.write(f)


def read_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) float32 points and (N, 3) uint8 colours of a PLY as ``write_ply`` writes it."""
    from plyfile import PlyData

    vertex = PlyData.read(str(path))["vertex"].data
    points = np.stack([vertex[name] for name in "xyz"], axis=1).astype(np.float32)
    colours = np.stack([vertex[name] for name in ("red", "green", "blue")], axis=1).astype(np.uint8)
    return points, colours
