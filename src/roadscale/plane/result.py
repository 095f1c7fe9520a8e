"""The result of a plane fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateFitError

__all__ = ["PlaneFit", "DegenerateFitError"]


@dataclass(frozen=True)
class PlaneFit:
    """A plane n . p = d fitted to 3D points.

    Attributes:
        normal: (3,) unit normal, oriented to point down (+Y, towards the road
            for a camera above it).
        offset: d, the signed distance from the origin (the camera) to the
            plane along ``normal``; > 0 for a plane below the camera. Same unit
            as the points.
        inliers: (N,) bool mask of the points accepted by the robust fit.
        residual_scale: robust standard deviation of the point-to-plane
            residuals (same unit as the points).
        method: "lmeds", "ransac" or "lstsq".
    """

    normal: np.ndarray
    offset: float
    inliers: np.ndarray
    residual_scale: float
    method: str

    @property
    def num_points(self) -> int:
        return int(self.inliers.size)

    @property
    def num_inliers(self) -> int:
        return int(np.count_nonzero(self.inliers))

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
            inliers=self.inliers,
            residual_scale=self.residual_scale * factor,
            method=self.method,
        )
