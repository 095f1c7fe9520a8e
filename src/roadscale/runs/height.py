"""``roadscale calibrate-height`` as a library: a drive's frames and speed -> the camera's height.

Each frame goes through the ordinary pipeline (its road plane in the depth's unit); consecutive
frames give the camera's motion in that unit (``odometry.depth_pnp_translation``, on the framed
images at their own resolution with the depth resized through the disparity); the speed file
gives the metres driven between the frames' times (``calibration.height``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..calibration.height import HeightEstimate, camera_height_from_motion
from ..networks.layers import disp_to_depth
from ..odometry import SpeedTrack, depth_pnp_translation

__all__ = ["PairRow", "estimate_camera_height"]


@dataclass(frozen=True)
class PairRow:
    """One frame pair: times (s), metres driven, motion and road distance in depth units, height (m)."""

    frame: str
    t0: float
    t1: float
    distance_m: float
    translation: float
    plane_offset: float
    camera_height: float
    reason: str


def estimate_camera_height(
    pipeline,
    frames: Iterable[tuple[str, float, np.ndarray]],
    speed: SpeedTrack,
    level: float = 0.9,
    progress: Callable | None = None,
) -> tuple[HeightEstimate, list[PairRow]]:
    """The camera height of one camera's drive.

    Args:
        pipeline: a ``MetricDepthPipeline`` of the drive's camera.
        frames: (name, time in seconds on the speed file's clock, (H, W, 3) uint8 RGB), in order.
        speed: the vehicle's speed (``odometry.read_speed``).
    """
    import cv2

    view = pipeline.view
    K_window = pipeline.camera.undistorted().cropped(view.top, view.left, view.height, view.width).K
    previous = None
    rows: list[PairRow] = []
    for name, time, rgb in frames:
        window = pipeline.prepare(rgb)
        result = pipeline.run([rgb])[0]
        scaled = disp_to_depth(result.disparity.astype(np.float64))[0].astype(np.float32)
        depth = 1.0 / cv2.resize(scaled, (view.width, view.height), interpolation=cv2.INTER_LINEAR)
        depth[~np.isfinite(depth)] = 0
        plane = result.calibration.plane
        offset = float(plane.offset) if result.calibration.ok and plane is not None else float("nan")
        if previous is not None:
            p_name, p_time, p_window, p_depth, p_offset = previous
            motion = depth_pnp_translation(p_window, window, p_depth, K_window)
            driven = speed.distance(p_time, time)
            reason = "" if motion.ok else motion.reason
            if not np.isfinite(p_offset):
                reason = reason or "no_road"
            height = (
                driven / motion.distance * p_offset if not reason and motion.distance > 0 else float("nan")
            )
            rows.append(PairRow(p_name, p_time, time, driven, motion.distance, p_offset, height, reason))
        previous = (name, time, window, depth, offset)
        if progress is not None:
            progress(1)
    estimate = camera_height_from_motion([r.distance_m for r in rows], [r.translation for r in rows],
                                         [r.plane_offset for r in rows], level=level)  # fmt: skip
    return estimate, rows
