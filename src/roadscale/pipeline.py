"""Image -> depth network -> road source -> calibration -> metric depth, for one camera.

``MetricDepthPipeline`` ties the stages together; each is replaceable: any
``DepthModel``, any road source (``roadscale.road_sources``: one ``road_mask(frame)``
call whatever the source), any calibrator with ``calibrate(depth, road_mask, K)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibration import Calibration, RoadCalibrator
from .errors import InputError
from .geometry import rescale_intrinsics
from .networks.layers import disp_to_depth
from .road_sources import RoadFrame, as_road_source

__all__ = ["MetricDepthPipeline", "FrameResult"]


@dataclass
class FrameResult:
    """One frame through the pipeline (arrays on the depth network's grid).

    Attributes:
        disparity: (h, w) sigmoid disparity of the network.
        relative_depth: (h, w) depth in the network's unknown unit.
        road_mask: (h, w) bool road pixels used.
        K: (3, 3) intrinsics of the (h, w) grid.
        calibration: scale, plane, pitch, roll, ok, reason.
        metric_depth: (h, w) metres, or None when the frame got no scale.
    """

    disparity: np.ndarray
    relative_depth: np.ndarray
    road_mask: np.ndarray
    K: np.ndarray
    calibration: Calibration
    metric_depth: np.ndarray | None


class MetricDepthPipeline:
    """Metric depth for images of one camera.

    Args:
        depth_model: a ``roadscale.networks.DepthModel``.
        road_source: a ``roadscale.road_sources.RoadSource`` (or a segmenter / ``GroundDetector``,
            wrapped by ``as_road_source``).
        K_image: (3, 3) intrinsics of the *original* images.
        image_size: (H, W) of the original images.
        calibrator: defaults to ``RoadCalibrator(camera_height)``.
    """

    def __init__(self, depth_model, road_source, K_image, image_size, camera_height=1.65, calibrator=None):
        self.depth_model = depth_model
        self.road_source = as_road_source(road_source)
        self.image_size = tuple(image_size)
        self.K = rescale_intrinsics(K_image, self.image_size, (depth_model.height, depth_model.width))
        self.calibrator = calibrator or RoadCalibrator(camera_height=camera_height)

    def run(self, images: list[np.ndarray]) -> list[FrameResult]:
        """Process a batch of (H, W, 3) uint8 images of the pipeline's size (one network call)."""
        for image in images:
            if image.shape[:2] != self.image_size:
                raise InputError(f"image is {image.shape[:2]}, the pipeline's camera is {self.image_size}")
        disparities = self.depth_model.predict_disparity(np.stack(images))
        results = []
        for image, disparity in zip(images, disparities, strict=True):
            depth = disp_to_depth(disparity.astype(np.float64))[1]
            mask = self.road_source.road_mask(RoadFrame(depth=depth, K=self.K, image=image))
            cal = self.calibrator.calibrate(depth, mask, self.K)
            metric = cal.metric_depth(depth) if cal.ok else None
            results.append(FrameResult(disparity, depth, mask, self.K, cal, metric))
        return results
