"""The result of a plane fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateFitError

__all__ = ["PlaneFit", "DegenerateFitError"]


@dataclass(frozen=True)
class PlaneFit:
    """A plane n . p = d fitted to 3D points.

    Two conventions, one plane: roadscale's ``normal . p = offset`` (unit normal pointing
    down, ``offset`` > 0 the camera's distance to a road below it), and the
    ``a x + b y + c z + d = 0`` form of open3d and pyransac3d, ``coefficients`` = (a, b, c, d) =
    (normal, -offset): the same normal, the opposite sign of d.

    Attributes:
        normal: (3,) unit normal, oriented to point down (+Y, towards the road
            for a camera above it).
        offset: d, the signed distance from the origin (the camera) to the
            plane along ``normal``; > 0 for a plane below the camera. Same unit
            as the points.
        inlier_mask: (N,) bool mask of the points accepted by the robust fit (open3d's
            ``segment_plane`` returns indices instead: see ``inlier_indices``).
        residual_scale: robust standard deviation of the point-to-plane
            residuals (same unit as the points).
        method: "lmeds", "ransac" or "lstsq".
    """

    normal: np.ndarray
    offset: float
    inlier_mask: np.ndarray
    residual_scale: float
    method: str

    @property
    def inliers(self) -> np.ndarray:
        """Deprecated name of ``inlier_mask`` (a bool mask, not indices)."""
        return self.inlier_mask

    @property
    def inlier_indices(self) -> np.ndarray:
        """(K,) int indices of the inliers, as open3d's ``segment_plane`` gives them."""
        return np.flatnonzero(self.inlier_mask)

    @property
    def coefficients(self) -> np.ndarray:
        """(4,) (a, b, c, d) with a x + b y + c z + d = 0: (normal, -offset)."""
        return np.append(self.normal, -self.offset)

    @property
    def num_points(self) -> int:
        return int(self.inlier_mask.size)

    @property
    def num_inliers(self) -> int:
        return int(np.count_nonzero(self.inlier_mask))

    @property
    def inlier_ratio(self) -> float:
        return self.num_inliers / max(self.num_points, 1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distance n . p - d of (N, 3) points (positive: beyond the plane)."""
        return np.asarray(points, dtype=np.float64) @ self.normal - self.offset

    def scaled(self, factor: float) -> PlaneFit:
        """The same plane after multiplying every point by ``factor`` > 0."""
        return PlaneFit(
            normal=self.normal,
            offset=self.offset * factor,
            inlier_mask=self.inlier_mask,
            residual_scale=self.residual_scale * factor,
            method=self.method,
        )
