"""The scaling methods the paper compares with, behind the same ``estimate(frame)`` interface.

- ``RawScale``: the network's output as it is (scale 1).
- ``GTMedianScale``: Monodepth2's per-frame ratio median(gt) / median(pred)
  (uses the LiDAR at test time: an upper reference, not a deployable method).
- ``GTSingleScale``: one scale, the median of per-frame GT ratios over a set
  of frames (the training set, or the test set itself), applied to every frame.
- ``FixedRoadPlane``: row (c) of the paper: a level road at the camera height
  gives a pseudo-LiDAR depth on the road pixels; the scale is the median ratio
  against it. Same road pixels as ``RoadCalibrator``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry.road_prior import RoadWindow, level_road_scale
from ..metrics import evaluation_mask, median_scale, resize_prediction
from ..nominal import NOMINAL_CAMERA_HEIGHT, ROAD_MAX_DISTANCE, ROAD_MAX_LATERAL
from ..validation import check_number
from .frame import Frame
from .result import Calibration, Reason
from .road import check_frame_arrays

__all__ = ["RawScale", "GTMedianScale", "GTSingleScale", "FixedRoadPlane"]


class RawScale:
    """Scale 1: the relative depth as the network gives it."""

    name = "raw"

    def estimate(self, frame: Frame) -> Calibration:
        return Calibration(scale=1.0, ok=True, method=self.name)


class GTMedianScale:
    """Per-frame median ratio against the ground truth, on Monodepth2's evaluation mask."""

    name = "gt_median"

    def __init__(self, crop: str | None = "garg"):
        self.crop = crop

    def ratio(self, frame: Frame) -> float | None:
        """median(gt) / median(pred) for the frame, or None when it has no valid ground truth."""
        if frame.gt_depth is None:
            return None
        gt = np.asarray(frame.gt_depth, dtype=np.float64)
        mask = evaluation_mask(gt, crop=self.crop)
        if not mask.any():
            return None
        pred = resize_prediction(frame.depth, gt.shape)
        return median_scale(gt, pred, mask)

    def estimate(self, frame: Frame) -> Calibration:
        ratio = self.ratio(frame)
        if ratio is None:
            return Calibration.failed(self.name, Reason.NO_GROUND_TRUTH)
        return Calibration(scale=ratio, ok=True, method=self.name)


class GTSingleScale:
    """One scale for every frame: the median of per-frame GT ratios over the frames it was fitted on.

    Give ``scale`` directly, or call ``fit(frames)``; ``scale_`` and ``ratios_``
    hold what was fitted.
    """

    def __init__(self, scale: float | None = None, name: str = "gt_single", crop="garg"):
        if scale is not None and not (np.isfinite(scale) and scale > 0):
            raise InputError(f"scale must be a positive finite number, got {scale}")
        self.name = name
        self.crop = crop
        self.scale_ = scale
        self.ratios_: np.ndarray | None = None

    def fit(self, frames: Iterable[Frame]) -> GTSingleScale:
        per_frame = GTMedianScale(crop=self.crop)
        ratios = [r for r in (per_frame.ratio(f) for f in frames) if r is not None]
        return self.fit_ratios(ratios)

    def fit_ratios(self, ratios: Iterable[float]) -> GTSingleScale:
        """Fit from per-frame GT ratios already computed (e.g. ``GTMedianScale`` scales)."""
        ratios = np.asarray([r for r in ratios if np.isfinite(r)], dtype=np.float64)
        if ratios.size == 0:
            raise InputError("no frame with valid ground truth to fit a single scale on")
        self.ratios_ = ratios
        self.scale_ = float(np.median(ratios))
        return self

    def estimate(self, frame: Frame) -> Calibration:
        if self.scale_ is None:
            return Calibration.failed(self.name, Reason.NOT_FITTED)
        return Calibration(scale=self.scale_, ok=True, method=self.name)


class FixedRoadPlane:
    """Scale from a level road at the camera height (pseudo-LiDAR on road pixels, median ratio)."""

    name = "fixed_plane"

    def __init__(
        self,
        camera_height: float = NOMINAL_CAMERA_HEIGHT,
        max_distance: float = ROAD_MAX_DISTANCE,
        max_lateral: float = ROAD_MAX_LATERAL,
        min_points: int = 100,
    ):
        self.window = RoadWindow(camera_height, max_distance, max_lateral)
        self.min_points = check_number("min_points", min_points, 1, integer=True)

    @property
    def camera_height(self) -> float:
        return self.window.camera_height

    def calibrate(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> Calibration:
        depth, road_mask, K = check_frame_arrays(depth, road_mask, K)
        selected = self.window.road_pixels(depth, road_mask, K)
        count = int(np.count_nonzero(selected))
        extra: dict[str, Any] = {"num_points": count, "camera_height": float(self.camera_height)}
        if count < self.min_points:
            return Calibration.failed(self.name, Reason.TOO_FEW_POINTS, **extra)
        rows = np.nonzero(selected)[0]
        scale = level_road_scale(rows, np.asarray(depth, dtype=np.float64)[selected], K, self.camera_height)
        return Calibration(scale=scale, ok=True, method=self.name, **extra)

    def estimate(self, frame: Frame) -> Calibration:
        if frame.road_mask is None or frame.K is None:
            return Calibration.failed(self.name, Reason.NO_ROAD_MASK)
        return self.calibrate(frame.depth, frame.road_mask, frame.K)
