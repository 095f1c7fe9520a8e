"""One ``evaluate`` run as a value, so that workers can rebuild its inputs (``runs.distributed``).

``EvalJob`` holds the command's paths and options; ``build_inputs`` opens the split's frames, the
predictions (a file or a depth network), the road source and the ground truth the same way in
every process; ``fill_cache`` evaluates a share of the frames into the run's content-keyed cache.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..kitti import KittiFrames, read_split_file
from ..road_sources import MaskFolderRoad, road_source_from_spec
from .inputs import GroundTruthFile, MaskFolder, PredictionSource
from .kitti_eval import ModelPredictions, check_prediction_array, evaluate_kitti
from .runner import EvalConfig

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["EvalJob", "build_inputs", "fill_cache"]


@dataclass(frozen=True)
class EvalJob:
    """The options of ``roadscale evaluate`` (validated by the command line)."""

    split: str
    config: EvalConfig
    cache_dir: str
    kitti_root: str | None = None
    object_root: str | None = None
    gt_kind: str = "forward"
    predictions: str | None = None
    pred_kind: str | None = None
    depth_model: str | None = None
    road_masks: str | None = None
    road_class: int | None = None
    road_source: str | None = None
    gt_file: str | None = None


def build_inputs(job: EvalJob):
    """(frames, predictions, road source or None, ground-truth file or None) of ``job``."""
    entries = read_split_file(Path(job.split))
    frames = KittiFrames(entries, raw_root=job.kitti_root, object_root=job.object_root, gt_kind=job.gt_kind)
    if job.predictions is not None:
        preds = PredictionSource(Path(job.predictions), job.pred_kind, frames.entries)
        check_prediction_array(preds, frames)
    else:
        from ..networks import load_depth_model

        preds = ModelPredictions(load_depth_model(Path(job.depth_model)), frames, str(job.depth_model))
    if job.road_masks is not None:
        road = MaskFolderRoad(MaskFolder(Path(job.road_masks), frames.entries, job.road_class))
    elif job.road_source is not None:
        road = road_source_from_spec(job.road_source, job.config.camera_height)
    else:
        road = None
    gt = GroundTruthFile(Path(job.gt_file)) if job.gt_file is not None else None
    return frames, preds, road, gt


def fill_cache(job: EvalJob, indices: list[int]) -> int:
    """Evaluate frames ``indices`` of ``job`` into its cache; how many."""
    frames, preds, road, gt = build_inputs(job)
    evaluate_kitti(frames, preds, road, job.config, cache_dir=job.cache_dir, gt_file=gt, only=indices)
    return len(indices)
