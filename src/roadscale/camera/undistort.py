"""Undo lens distortion before the network (OpenCV's ``initUndistortRectifyMap`` + ``remap``;
``cv2.fisheye.initUndistortRectifyMap`` for a fisheye lens).

The undistorted image keeps the camera's K (a pinhole with the same focal length and
principal point), so every later stage sees ``camera.undistorted()``; a fisheye's view
beyond that pinhole's field of view is cut off. The maps are
computed once per camera; each frame is one bilinear remap.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .model import Camera

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["Undistorter"]


class Undistorter:
    """``Undistorter(camera)(image)``: the (H, W, 3) uint8 image as a pinhole camera would see it."""

    def __init__(self, camera: Camera):
        import cv2

        if not camera.is_distorted:
            raise InputError(f"{camera.name}: the camera has no distortion to undo")
        self.camera = camera
        D = np.asarray(camera.distortion, dtype=np.float64)
        size = (camera.width, camera.height)
        if camera.fisheye:
            self._maps = cv2.fisheye.initUndistortRectifyMap(
                camera.K, D, np.eye(3), camera.K, size, cv2.CV_16SC2
            )
        else:
            self._maps = cv2.initUndistortRectifyMap(camera.K, D, None, camera.K, size, cv2.CV_16SC2)

    def __call__(self, image: np.ndarray) -> np.ndarray:
        import cv2

        if image.shape[:2] != self.camera.size:
            raise InputError(
                f"image is {image.shape[1]}x{image.shape[0]}, its camera is "
                f"{self.camera.width}x{self.camera.height}"
            )
        return cv2.remap(image, *self._maps, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
