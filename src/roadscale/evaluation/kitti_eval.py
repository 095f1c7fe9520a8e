"""Evaluate predictions on a KITTI split: frames, ground truth, road masks -> ``evaluate_frames``."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..calibration import Reason
from ..errors import InputError
from ..imaging import resize_mask
from ..io.paths import file_sha256, files_sha256
from ..kitti import KittiFrames, lidar_ground
from .inputs import GroundTruthFile, MaskFolder, PredictionSource
from .runner import EvalConfig, EvalResult, FrameInputs, evaluate_frames

__all__ = [
    "evaluate_kitti",
    "check_prediction_array",
    "RoadSource",
    "ModelPredictions",
    "lidar_road_source",
    "mask_folder_source",
    "segmenter_road_source",
    "ground_road_source",
]

#: ``road(i, frames, depth, K) -> (h, w) bool`` road mask of frame i on the prediction's grid.
RoadSource = Callable[[int, KittiFrames, np.ndarray, np.ndarray], np.ndarray]


def mask_folder_source(folder: MaskFolder) -> RoadSource:
    def road(i, frames, depth, K):
        mask = folder.mask(i)
        return mask if mask.shape == depth.shape else resize_mask(mask, depth.shape)

    road.mask_folder = folder  # its files key the evaluation cache
    return road


def lidar_road_source(ground_tolerance: float = 0.10) -> RoadSource:
    """Oracle road: pixels of Velodyne points within ``ground_tolerance`` of the LiDAR's ground plane."""

    def road(i, frames, depth, K):
        if not frames.has_velodyne(i):
            return None  # a failed frame of its own: Reason.NO_LIDAR
        ground = lidar_ground(frames.velodyne(i), frames.calibration(i), ground_tolerance=ground_tolerance)
        return resize_mask(ground.ground_mask, depth.shape)

    road.missing_reason = Reason.NO_LIDAR
    return road


def segmenter_road_source(segmenter) -> RoadSource:
    """A road segmentation network run on each frame's image (``segmenter.road_mask(image)``)."""

    def road(i, frames, depth, K):
        return resize_mask(segmenter.road_mask(frames.image(i)), depth.shape)

    return road


def ground_road_source(detector) -> RoadSource:
    """The segmentation-free ground detector on the predicted depth itself."""

    def road(i, frames, depth, K):
        return detector.road_mask(depth, K)

    return road


class ModelPredictions:
    """Predictions made on the fly by a depth network (``DepthModel``) from each frame's image."""

    def __init__(self, model, frames: KittiFrames, folder: str):
        self.model = model
        self.frames = frames
        self.folder = folder

    def identity(self) -> str:
        files = [Path(self.folder) / name for name in ("encoder.pth", "depth.pth")]
        return f"model:{files_sha256(files)}:{self.model.arch}"

    def depth(self, i: int) -> np.ndarray:
        return self.model.predict_depth(self.frames.image(i))[0]


def _check_prediction(depth: np.ndarray, frames: KittiFrames, i: int) -> None:
    h, w = frames.image_size(i)
    if depth.ndim != 2:
        raise InputError(f"prediction of split line {i + 1} has shape {depth.shape}, expected (h, w)")
    ratio = (depth.shape[1] / depth.shape[0]) / (w / h)
    if not 0.8 < ratio < 1.25:  # networks train at slightly other aspects (640x192 for 1242x375)
        raise InputError(
            f"prediction of split line {i + 1} '{frames.entries[i].line()}' is {depth.shape[0]}x"
            f"{depth.shape[1]}, which does not match the image's aspect ({h}x{w})"
        )


def check_prediction_array(predictions, frames: KittiFrames) -> None:
    """An (N, h, w) prediction array of the wrong aspect fails here, before any output is written."""
    if isinstance(predictions, PredictionSource) and predictions.frame_file(0) is None and len(frames):
        _check_prediction(predictions.depth(0), frames, 0)


def evaluate_kitti(
    frames: KittiFrames,
    predictions: PredictionSource | ModelPredictions,
    road: RoadSource | None,
    config: EvalConfig,
    cache_dir: str | Path | None = None,
    gt_file: GroundTruthFile | None = None,
    road_key: str = "",
    progress=None,
) -> EvalResult:
    """Run the paper's evaluation over ``frames`` (see ``evaluate_frames``)."""
    if gt_file is not None and len(gt_file) != len(frames):
        raise InputError(f"{gt_file.path}: holds {len(gt_file)} frames but the split has {len(frames)} lines")
    check_prediction_array(predictions, frames)
    names = [e.name for e in frames.entries]
    sequences = [e.folder for e in frames.entries]
    # The cache is keyed by content: weights, predictions, masks, scans, images, calibration.
    gt_id = file_sha256(gt_file.path) if gt_file is not None else frames.gt_kind
    key = hashlib.sha256(f"{predictions.identity()}|{road_key}|{gt_id}".encode()).hexdigest()
    missing_reason = getattr(road, "missing_reason", Reason.NO_ROAD_MASK)

    def frame_key(i: int) -> str:
        files = list(frames.input_files(i))
        for source in (predictions, getattr(road, "mask_folder", None)):
            frame_file = getattr(source, "frame_file", None)
            if frame_file is not None:
                files.append(frame_file(i))
        return files_sha256(f for f in files if f is not None)

    def load(i: int) -> FrameInputs:
        depth = predictions.depth(i)
        _check_prediction(depth, frames, i)
        K = frames.calibration(i).K_for(depth.shape)
        mask = road(i, frames, depth, K) if road is not None else None
        gt = gt_file.depth(i) if gt_file is not None else frames.ground_truth(i)[0]
        return FrameInputs(
            name=names[i], sequence=sequences[i], depth=depth, K=K, road_mask=mask, gt_depth=gt,
            road_missing_reason=missing_reason if road is not None else Reason.NO_ROAD_MASK,
        )  # fmt: skip

    return evaluate_frames(names, load, config, cache_dir, key, progress, frame_key=frame_key)
