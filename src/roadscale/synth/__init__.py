"""Synthetic scenes and a synthetic driving world with exact ground truth."""

from .plane_points import noisy_plane_points
from .plane_scene import PlaneScene, plane_scene
from .reader import read_dense_depth, read_drive_truth, read_labels, read_road_mask
from .surfaces import LABELS, Surface
from .world import CameraState, SynthFrame, SynthWorld
from .writer import SYNTH_DATE, claim_camera_folder, drive_folder, write_sequence

__all__ = [
    "LABELS",
    "Surface",
    "SYNTH_DATE",
    "CameraState",
    "PlaneScene",
    "SynthFrame",
    "SynthWorld",
    "drive_folder",
    "noisy_plane_points",
    "plane_scene",
    "write_sequence",
    "claim_camera_folder",
    "read_dense_depth",
    "read_drive_truth",
    "read_labels",
    "read_road_mask",
]
