"""Evaluate predictions on a KITTI split: frames, ground truth, road masks -> ``evaluate_frames``."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ..calibration import Frame, GTSingleScale
from ..errors import InputError
from ..io.paths import file_sha256, files_sha256
from ..kitti import KittiFrames
from ..road_sources import PerFrameFiles, RoadFrame, RoadSource
from .inputs import GroundTruthFile, PredictionSource
from .rows import PAPER_ROWS, ROAD, Row
from .runner import EvalConfig, EvalResult, FrameInputs, evaluate_frames

__all__ = ["evaluate_kitti", "check_prediction_array", "single_scale_of", "ModelPredictions"]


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


def single_scale_of(frames: KittiFrames, predictions, progress=None) -> float:
    """The paper's row (a) on a training set: ``GTSingleScale`` fitted on these frames' predictions."""
    indices = range(len(frames)) if progress is None else progress(range(len(frames)))
    fit = GTSingleScale().fit(
        Frame(depth=predictions.depth(i), gt_depth=frames.ground_truth(i)[0]) for i in indices
    )
    return float(fit.scale_)


def check_prediction_array(predictions, frames: KittiFrames) -> None:
    """An (N, h, w) prediction array of the wrong aspect fails here, before any output is written."""
    if isinstance(predictions, PredictionSource) and predictions.frame_file(0) is None and len(frames):
        _check_prediction(predictions.depth(0), frames, 0)


def evaluate_kitti(
    frames: KittiFrames,
    predictions: PredictionSource | ModelPredictions,
    roads: RoadSource | dict[str, RoadSource | None] | None,
    config: EvalConfig,
    cache_dir: str | Path | None = None,
    gt_file: GroundTruthFile | None = None,
    progress=None,
    rows: tuple[Row, ...] = PAPER_ROWS,
    only=None,
) -> EvalResult | None:
    """Run the paper's evaluation over ``frames`` (see ``evaluate_frames``).

    Args:
        roads: the road source of the road rows (``rows.ROAD``), or a dict of road-source name
            -> source (the demo adds ``rows.ORACLE``); None: no road (the road rows fail).
        rows: the rows to compute, in one pass.
        only: frame indices to compute and cache, returning None (``runner.evaluate_frames``).
    """
    if gt_file is not None and len(gt_file) != len(frames):
        raise InputError(f"{gt_file.path}: holds {len(gt_file)} frames but the split has {len(frames)} lines")
    check_prediction_array(predictions, frames)
    if not isinstance(roads, dict):
        roads = {ROAD: roads}
    roads = {name: source for name, source in roads.items() if source is not None}
    names = [e.name for e in frames.entries]
    sequences = [e.folder for e in frames.entries]
    # The cache is keyed by content: weights, predictions, masks, scans, images, calibration.
    gt_id = file_sha256(gt_file.path) if gt_file is not None else frames.gt_kind
    road_ids = ";".join(f"{name}={source.identity}" for name, source in sorted(roads.items()))
    key = hashlib.sha256(f"{predictions.identity()}|{road_ids}|{gt_id}".encode()).hexdigest()

    def frame_key(i: int) -> str:
        files = list(frames.input_files(i))
        for source in (predictions, *roads.values()):
            if isinstance(source, PerFrameFiles):
                files.append(source.frame_file(i))
        return files_sha256(f for f in files if f is not None)

    def load(i: int) -> FrameInputs:
        depth = predictions.depth(i)
        _check_prediction(depth, frames, i)
        K = frames.calibration(i).K_for(depth.shape)
        road_frame = RoadFrame(depth=depth, K=K, frames=frames, index=i)
        masks = {name: source.road_mask(road_frame) for name, source in roads.items()}
        missing = {name: roads[name].missing_reason for name, mask in masks.items() if mask is None}
        gt = gt_file.depth(i) if gt_file is not None else frames.ground_truth(i)[0]
        return FrameInputs(
            name=names[i],
            sequence=sequences[i],
            depth=depth,
            K=K,
            gt_depth=gt,
            road_masks=masks,
            road_missing=missing,
        )

    return evaluate_frames(
        names, load, config, cache_dir, key, progress, frame_key=frame_key, rows=rows, only=only
    )
