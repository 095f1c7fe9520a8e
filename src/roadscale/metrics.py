"""Depth metrics and Monodepth2's KITTI evaluation protocol (numpy).

- ``compute_errors``: abs_rel, sq_rel, rmse, rmse_log, a1, a2, a3 exactly as
  Monodepth2's ``evaluate_depth.py`` computes them for one frame.
- ``evaluation_mask``: 1e-3 < gt < 80 inside the Garg crop.
- ``resize_prediction``: a predicted depth map brought to the ground truth's
  size the way Monodepth2 does it (bilinear on the *disparity*, then inverted).
- ``median_scale``: the per-frame GT median ratio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .imaging import resize_bilinear

__all__ = [
    "clamp_depth",
    "evaluate_metric",
    "METRIC_NAMES",
    "MIN_DEPTH",
    "MAX_DEPTH",
    "DepthErrors",
    "compute_errors",
    "garg_crop_mask",
    "evaluation_mask",
    "resize_bilinear",
    "resize_prediction",
    "median_scale",
    "evaluate_scaled",
    "mean_errors",
]

MIN_DEPTH = 1e-3
MAX_DEPTH = 80.0
METRIC_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")

# Garg et al.'s crop as fractions of the image (Monodepth2's evaluate_depth.py).
_GARG_ROWS = (0.40810811, 0.99189189)
_GARG_COLS = (0.03594771, 0.96405229)


@dataclass(frozen=True)
class DepthErrors:
    """The seven standard depth metrics of one frame (or their mean over frames)."""

    abs_rel: float
    sq_rel: float
    rmse: float
    rmse_log: float
    a1: float
    a2: float
    a3: float

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name in METRIC_NAMES}

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, name)) for name in METRIC_NAMES)


def compute_errors(gt: np.ndarray, pred: np.ndarray) -> DepthErrors:
    """Errors between matching 1-D arrays of ground-truth and predicted depth (> 0, metres)."""
    gt = np.asarray(gt, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if gt.shape != pred.shape or gt.size == 0:
        raise InputError(f"gt and pred must be equal, non-empty shapes; got {gt.shape}, {pred.shape}")
    thresh = np.maximum(gt / pred, pred / gt)
    a1 = (thresh < 1.25).mean()
    a2 = (thresh < 1.25**2).mean()
    a3 = (thresh < 1.25**3).mean()
    rmse = np.sqrt(((gt - pred) ** 2).mean())
    rmse_log = np.sqrt(((np.log(gt) - np.log(pred)) ** 2).mean())
    abs_rel = np.mean(np.abs(gt - pred) / gt)
    sq_rel = np.mean(((gt - pred) ** 2) / gt)
    return DepthErrors(abs_rel, sq_rel, rmse, rmse_log, a1, a2, a3)


def mean_errors(errors: list[DepthErrors]) -> DepthErrors:
    """Per-metric mean over frames (Monodepth2 averages frames, not pixels)."""
    if not errors:
        raise InputError("no frames to average")
    table = np.array([e.as_tuple() for e in errors])
    return DepthErrors(*table.mean(axis=0))


def garg_crop_mask(shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the Garg crop (rows 153:371, cols 44:1197 for 375x1242)."""
    h, w = shape
    mask = np.zeros((h, w), dtype=bool)
    r0, r1 = int(_GARG_ROWS[0] * h), int(_GARG_ROWS[1] * h)
    c0, c1 = int(_GARG_COLS[0] * w), int(_GARG_COLS[1] * w)
    mask[r0:r1, c0:c1] = True
    return mask


def evaluation_mask(
    gt: np.ndarray,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
    crop: str | None = "garg",
) -> np.ndarray:
    """(H, W) bool of the pixels that count: min_depth < gt < max_depth, inside the crop.

    ``crop`` is "garg" (the Eigen split protocol) or None.
    """
    gt = np.asarray(gt)
    if gt.ndim != 2:
        raise InputError(f"gt must be (H, W), got shape {gt.shape}")
    with np.errstate(invalid="ignore"):
        mask = (gt > min_depth) & (gt < max_depth)
    if crop == "garg":
        mask &= garg_crop_mask(gt.shape)
    elif crop is not None:
        raise InputError(f"crop must be 'garg' or None, got {crop!r}")
    return mask


def resize_prediction(depth: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Predicted depth resized to ``shape`` through its disparity, as Monodepth2 evaluates.

    Pixels without a depth (<= 0 or non-finite) count as zero disparity.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape == tuple(shape):
        return depth
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(np.isfinite(depth) & (depth > 0), 1.0 / depth, 0.0)
        resized = resize_bilinear(disparity, shape)
        return np.where(resized > 0, 1.0 / resized, 0.0)


def median_scale(gt: np.ndarray, pred: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Monodepth2's per-frame ratio median(gt) / median(pred) over ``mask`` (default: evaluation mask).

    ``pred`` must already have the ground truth's shape (see ``resize_prediction``).
    """
    gt = np.asarray(gt, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if gt.shape != pred.shape:
        raise InputError(f"gt {gt.shape} and pred {pred.shape} must have the same shape")
    if mask is None:
        mask = evaluation_mask(gt)
    if not mask.any():
        raise InputError("the ground truth has no valid pixel inside the evaluation mask")
    return float(np.median(gt[mask]) / np.median(pred[mask]))


def evaluate_scaled(
    gt: np.ndarray,
    pred: np.ndarray,
    scale: float,
    mask: np.ndarray | None = None,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
) -> DepthErrors:
    """Errors of ``scale * pred`` against ``gt`` on the evaluation mask, with Monodepth2's clamping.

    ``gt`` and ``pred`` are (H, W) at the ground truth's size; pred is clamped
    to [min_depth, max_depth] after scaling.
    """
    gt = np.asarray(gt, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if gt.shape != pred.shape:
        raise InputError(f"gt {gt.shape} and pred {pred.shape} must have the same shape")
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"scale must be a positive finite number, got {scale}")
    if mask is None:
        mask = evaluation_mask(gt, min_depth, max_depth)
    if not mask.any():
        raise InputError("the ground truth has no valid pixel inside the evaluation mask")
    scaled = np.clip(pred[mask] * scale, min_depth, max_depth)
    return compute_errors(gt[mask], scaled)


def clamp_depth(metric: np.ndarray, min_depth: float = MIN_DEPTH, max_depth: float = MAX_DEPTH) -> np.ndarray:
    """Monodepth2's clamp of a metric depth map, with NaN (no depth: beyond a shifted calibration's
    horizon, ``Calibration.metric_depth``) taken as the farthest, ``max_depth``."""
    metric = np.asarray(metric, dtype=np.float64)
    return np.clip(np.where(np.isnan(metric), max_depth, metric), min_depth, max_depth)


def evaluate_metric(
    gt: np.ndarray,
    metric: np.ndarray,
    mask: np.ndarray,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
) -> DepthErrors:
    """Errors of a metric depth map (H, W, metres; NaN = beyond the horizon) on ``mask``'s pixels."""
    gt = np.asarray(gt, dtype=np.float64)
    if gt.shape != np.shape(metric):
        raise InputError(f"gt {gt.shape} and metric depth {np.shape(metric)} must have the same shape")
    if not mask.any():
        raise InputError("the ground truth has no valid pixel inside the evaluation mask")
    return compute_errors(gt[mask], clamp_depth(np.asarray(metric)[mask], min_depth, max_depth))
