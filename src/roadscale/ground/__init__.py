"""Road sources that need no segmentation network."""

from .detector import GroundDetector, surface_normals

__all__ = ["GroundDetector", "surface_normals"]
