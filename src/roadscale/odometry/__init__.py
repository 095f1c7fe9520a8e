"""Ego-motion between frames, and the metric scale it gives with the vehicle's speed.

``road_plane_motion``: the camera's translation over its height from the road's homography
between two frames (no depth: the road's image motion alone).
``depth_pnp_translation``: the camera's translation between two frames, in the unit of the
first frame's predicted depth (ORB matches, the depth back-projects frame t's keypoints, a RANSAC
PnP on frame t+1's): no pose network needed, any depth network's unit. ``speed``: vehicle speed
files (a CSV of time and speed, a KITTI OXTS folder, a GPX or NMEA log (``gnss``), a bag's
odometry topic), their clock tied to the frames', and the distance driven between frames.
"""

from .homography import PlaneMotion, plane_homography, road_plane_motion
from .pnp import PairMotion, depth_pnp_translation
from .speed import FrameClock, SpeedTrack, onto_frames_clock, read_speed

__all__ = [
    "FrameClock",
    "PairMotion",
    "PlaneMotion",
    "SpeedTrack",
    "depth_pnp_translation",
    "onto_frames_clock",
    "plane_homography",
    "read_speed",
    "road_plane_motion",
]
