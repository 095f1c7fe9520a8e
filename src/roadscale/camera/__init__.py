"""Cameras: ``Camera`` (K, size, height above the road, mounting, distortion), camera files,
undistortion and the framing of images for a depth network."""

from .files import CAMERA_FILE_EXTS, read_camera_file, write_camera_file
from .framing import FRAMINGS, FramedView, Framing
from .model import Camera
from .undistort import Undistorter

__all__ = [
    "CAMERA_FILE_EXTS",
    "Camera",
    "FRAMINGS",
    "FramedView",
    "Framing",
    "Undistorter",
    "read_camera_file",
    "write_camera_file",
]
