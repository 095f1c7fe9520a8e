"""``roadscale calibrate-height`` as a library: a drive's frames and speed -> the camera's height.

Each frame goes through the ordinary pipeline (its road plane in the depth's unit); consecutive
frames give the camera's motion in that unit: measured by PnP on the predicted depth
(``odometry.depth_pnp_translation``, on the framed images at their own resolution with the depth
resized through the disparity), or predicted by a Monodepth2-style pose network trained with the
depth network (``pose_model``: its translation shares the depth's unit); the speed file gives the
metres driven between the frames' times (``calibration.height``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..calibration.height import HeightEstimate, camera_height_from_motion
from ..networks.layers import disp_to_depth
from ..odometry import SpeedTrack, depth_pnp_translation

__all__ = ["PairRow", "estimate_camera_height", "pose_translation"]


def pose_translation(pose_model, image_t: np.ndarray, image_next: np.ndarray) -> float:
    """|t| of a Monodepth2 pose network from frame t to t+1, in its depth network's unit.

    ``image_t``, ``image_next``: (h, w, 3) uint8 at the network's size; the pose encoder takes the
    pair as 6 channels in [0, 1], frame t first (Monodepth2's order for a later source frame).
    """
    import torch

    pair = np.concatenate([image_t, image_next], axis=2).transpose(2, 0, 1)[None]
    x = torch.from_numpy(np.ascontiguousarray(pair)).float().div_(255.0)
    device = next(pose_model.parameters()).device
    with torch.no_grad():
        _, translation = pose_model(x.to(device))
    return float(translation[0, 0, 0].norm())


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
    pose_model=None,
) -> tuple[HeightEstimate, list[PairRow]]:
    """The camera height of one camera's drive.

    Args:
        pipeline: a ``MetricDepthPipeline`` of the drive's camera.
        frames: (name, time in seconds on the speed file's clock, (H, W, 3) uint8 RGB), in order.
        speed: the vehicle's speed (``odometry.read_speed``).
        pose_model: a ``networks.PoseModel`` of the depth network (``load_pose_model``), or None
            to measure the motion by PnP.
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
            p_name, p_time, p_window, p_depth, p_offset, p_small = previous
            if pose_model is None:
                motion = depth_pnp_translation(p_window, window, p_depth, K_window)
                moved, reason = motion.distance, ("" if motion.ok else motion.reason)
            else:
                moved, reason = pose_translation(pose_model, p_small, result.image), ""
            driven = speed.distance(p_time, time)
            if not np.isfinite(p_offset):
                reason = reason or "no_road"
            height = driven / moved * p_offset if not reason and moved > 0 else float("nan")
            rows.append(PairRow(p_name, p_time, time, driven, moved, p_offset, height, reason))
        previous = (name, time, window, depth, offset, result.image)
        if progress is not None:
            progress(1)
    estimate = camera_height_from_motion([r.distance_m for r in rows], [r.translation for r in rows],
                                         [r.plane_offset for r in rows], level=level)  # fmt: skip
    return estimate, rows
