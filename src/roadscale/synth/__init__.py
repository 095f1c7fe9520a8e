"""Synthetic scenes with exact ground truth."""

from .plane_points import noisy_plane_points
from .plane_scene import PlaneScene, plane_scene

__all__ = ["PlaneScene", "noisy_plane_points", "plane_scene"]
