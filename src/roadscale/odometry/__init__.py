"""Ego-motion in the depth network's unit, and the metric scale it gives with the vehicle's speed.

``depth_pnp_translation``: the camera's translation between two frames, in the unit of the
first frame's predicted depth (ORB matches, the depth back-projects frame t's keypoints, a RANSAC
PnP on frame t+1's): no pose network needed, any depth network's unit. ``speed``: vehicle speed
files (a CSV of time and speed, or a KITTI OXTS folder) and the distance driven between frames.
"""

from .pnp import PairMotion, depth_pnp_translation
from .speed import SpeedTrack, read_speed

__all__ = ["PairMotion", "SpeedTrack", "depth_pnp_translation", "read_speed"]
