"""`roadscale evaluate` and `roadscale export-gt`: the paper's evaluation on a KITTI split."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer
from tqdm import tqdm

from ..calibration import CalibrationKind
from ..calibration.floors import resolve_interval
from ..evaluation import EvalConfig, export_ground_truth
from ..evaluation.inputs import PRED_KINDS
from ..evaluation.job import EvalJob, build_inputs
from ..evaluation.kitti_eval import ModelPredictions, evaluate_kitti, single_scale_of
from ..evaluation.report import write_report
from ..evaluation.runner import FAILURE_POLICIES
from ..io.paths import check_output_file, check_output_folder
from ..io.run_folder import lock_folder
from ..kitti import KittiFrames, read_split_file
from ..kitti.dataset import GT_KINDS
from ..nominal import NOMINAL_CAMERA_HEIGHT, ROAD_MAX_DISTANCE, ROAD_MAX_LATERAL
from ..road_spec import parse_road_spec
from ..runs.distributed import evaluate_on_ray
from .common import UserError, console, print_metrics_table, reports_errors, say
from .options import CameraHeight, IntervalFloor, MaxDistance, MaxLateral, RayWorkers, Seed, in_range, one_of

# torch imported where used: the command line starts, and the numpy core runs, without loading it.


def _progress(desc: str):
    return lambda it: tqdm(it, desc=desc, unit="frame", dynamic_ncols=True, leave=False)


def _frames(split: Path, kitti_root: Path | None, object_root: Path | None, gt_kind: str) -> KittiFrames:
    entries = read_split_file(split)
    return KittiFrames(entries, raw_root=kitti_root, object_root=object_root, gt_kind=gt_kind)


def print_table1(result) -> None:
    print_metrics_table(result.rows, "Table 1 (ours; paper's value in brackets)")


def _check_sources(predictions, pred_kind, depth_model, road_masks, road_source, train_split, train_scale):
    """Which depth and road sources evaluate was given: one of each kind, each complete."""
    if (predictions is None) == (depth_model is None):
        raise UserError("give --predictions (with --pred-kind) or --depth-model, one of them")
    if predictions is not None and pred_kind is None:
        raise UserError("say what the predictions hold: --pred-kind depth or --pred-kind disparity")
    if depth_model is not None:
        from ..networks.downloads import resolve_depth_model

        resolve_depth_model(depth_model, "--depth-model", fetch=False)  # a folder, a release or shipped
    if road_masks is not None and road_source is not None:
        raise UserError("give --road-masks or --road-source, not both")
    if road_source is not None:
        parse_road_spec(road_source)
    if train_split is not None and (depth_model is None or train_scale is not None):
        raise UserError("--train-split needs --depth-model, and replaces --train-scale")


Split = Annotated[Path, typer.Option(help="Split file: 'folder frame l|r' per line (Eigen format).")]
Predictions = Annotated[
    Path, typer.Option(help="(N, h, w) .npy in split order, or a folder of per-frame files.")
]
PredKind = Annotated[
    str, typer.Option(help="What the predictions hold: 'depth' or 'disparity'."), one_of(PRED_KINDS)
]
EvalDepthModel = Annotated[
    str,
    typer.Option(
        "--depth-model",
        help="Instead of --predictions: a Monodepth2-style checkpoint folder run on the images, an official "
        "Monodepth2 release's name (mono_640x192, ...: downloaded once) or shipped (the package's own).",
    ),
]
Out = Annotated[Path, typer.Option("--out", "-o", help="Output folder for the report and the cache.")]
KittiRoot = Annotated[Path, typer.Option(help="KITTI raw root (holding 2011_09_26/...).")]
ObjectRoot = Annotated[Path, typer.Option(help="KITTI object root (holding training/...).")]
RoadMasks = Annotated[Path, typer.Option(help="Folder of road mask PNGs named like the predictions.")]
EvalRoadSource = Annotated[
    str,
    typer.Option(
        "--road-source",
        help="Instead of --road-masks: 'lidar' (oracle road from the LiDAR ground plane), 'ground' "
        "(the segmentation-free detector on the predicted depth) or a road model KIND:PATH[@HxW], "
        "e.g. espnetv2:espnetv2_s_2.0_city_1024x512.pth.",
    ),
]
RoadClass = Annotated[
    int, typer.Option(help="Road masks are label images: this id is road."), in_range(0, 65535)
]
GtFile = Annotated[Path, typer.Option(help="Ground truth from `roadscale export-gt` (else from the scans).")]
GtKind = Annotated[
    str, typer.Option(help="Velodyne depth: 'forward' (Monodepth2) or 'camera_z'."), one_of(GT_KINDS)
]
TrainScale = Annotated[
    float,
    typer.Option(help="Row (a): the GT single scale of a training set."),
    in_range(0, None, low_open=True),
]
TrainSplit = Annotated[
    Path, typer.Option(help="Row (a) from these frames instead: their median GT ratio (needs --depth-model).")
]
OnFailure = Annotated[
    str,
    typer.Option(
        help="Frames the road method cannot calibrate: 'none' (excluded, the paper's protocol), "
        "'last' (last good scale) or 'median' (the sequence's median scale).",
    ),
    one_of(FAILURE_POLICIES),
]
Ablations = Annotated[bool, typer.Option(help="Run Tables 3 and 4 (the distance and width sweeps).")]
Ray = Annotated[
    str,
    typer.Option(
        help="Evaluate the frames over Ray first ('local' or a cluster's ADDRESS): workers fill the "
        "cache, then this process builds the same tables from it.",
    ),
]


@reports_errors
def evaluate(
    split: Split = ...,
    predictions: Predictions = None,
    pred_kind: PredKind = None,
    depth_model: EvalDepthModel = None,
    out: Out = ...,
    kitti_root: KittiRoot = None,
    object_root: ObjectRoot = None,
    road_masks: RoadMasks = None,
    road_source: EvalRoadSource = None,
    road_class: RoadClass = None,
    gt_file: GtFile = None,
    gt_kind: GtKind = "forward",
    camera_height: CameraHeight = NOMINAL_CAMERA_HEIGHT,
    max_distance: MaxDistance = ROAD_MAX_DISTANCE,
    max_lateral: MaxLateral = ROAD_MAX_LATERAL,
    train_scale: TrainScale = None,
    train_split: TrainSplit = None,
    on_failure: OnFailure = "none",
    ablations: Ablations = True,
    seed: Seed = 0,
    ray: Ray = None,
    ray_workers: RayWorkers = None,
    interval_floor: IntervalFloor = None,
):
    """Every scaling method on a split: Table 1, Tables 3-4, Figure 1, per-frame CSV, JSON, Markdown."""
    # Every option and path is checked before any frame, model or ground truth is read.
    _check_sources(predictions, pred_kind, depth_model, road_masks, road_source, train_split, train_scale)
    from ..networks.downloads import resolve_depth_model

    inputs = [split, kitti_root, object_root, predictions, road_masks, gt_file, train_split, depth_model]
    check_output_folder(out, "--out", inputs=inputs, outputs=("cache",))
    if depth_model is not None:  # every option checked: a release may download now
        depth_model = str(resolve_depth_model(depth_model, "--depth-model", fetch=True))

    shift_floor = resolve_interval(depth_model, interval_floor, CalibrationKind.SCALE_SHIFT)[0]
    interval_floor, jitter, note = resolve_interval(depth_model, interval_floor)
    console.print(f"{note}; scale + shift row {shift_floor:g}", markup=False, highlight=False)
    config = EvalConfig(
        camera_height=camera_height,
        max_distance=max_distance,
        max_lateral=max_lateral,
        seed=seed,
        train_scale=train_scale,
        on_failure=on_failure,
        interval_floor=interval_floor,
        shift_interval_floor=shift_floor,
        fused_jitter=jitter,
        **({} if ablations else {"distances": (), "laterals": ()}),
    )
    job = EvalJob(
        split=str(split),
        config=config,
        cache_dir=str(out / "cache"),
        kitti_root=str(kitti_root) if kitti_root else None,
        object_root=str(object_root) if object_root else None,
        gt_kind=gt_kind,
        predictions=str(predictions) if predictions else None,
        pred_kind=pred_kind,
        depth_model=str(depth_model) if depth_model else None,
        road_masks=str(road_masks) if road_masks else None,
        road_class=road_class,
        road_source=road_source,
        gt_file=str(gt_file) if gt_file else None,
    )
    _run_evaluation(job, split, train_split, out, ray, ray_workers)


def _run_evaluation(job: EvalJob, split: Path, train_split: Path | None, out: Path, ray, ray_workers) -> None:
    """Read the inputs, the training-set scale where asked, the frames (over Ray where asked), the report."""
    config = job.config
    kitti_root = Path(job.kitti_root) if job.kitti_root else None
    object_root = Path(job.object_root) if job.object_root else None
    frames, preds, road, gt = build_inputs(job)
    if road is None:
        console.print("no road masks given: the road rows will be n/a", style="yellow", markup=False)
    if train_split is not None:
        train_frames = _frames(train_split, kitti_root, object_root, job.gt_kind)
        train_scale = single_scale_of(
            train_frames, ModelPredictions(preds.model, train_frames, ""), _progress("train scale")
        )
        console.print(
            f"GT single scale of {train_split.name} ({len(train_frames)} frames): {train_scale:.3f}",
            markup=False,
        )
        config = replace(config, train_scale=train_scale)
        job = replace(job, config=config)
    with lock_folder(out, "--out"):
        if ray is not None:
            evaluate_on_ray(job, len(frames), ray, workers=ray_workers, say=say)
        result = evaluate_kitti(
            frames,
            preds,
            road,
            config,
            cache_dir=out / "cache",
            gt_file=gt,
            progress=_progress("evaluate"),
        )
        paths = write_report(result, out, title=f"{split.name}: per-frame scale")
    print_table1(result)
    failures = sum(result.failures.values())
    console.print(
        f"road method failed on {failures} of {len(result.names)} frames {result.failures or ''}",
        markup=False,
    )
    console.print(
        f"report: {paths['markdown']}  figure: {paths['figure']}  per-frame: {paths['csv']}", markup=False
    )


@reports_errors
def export_gt(
    split: Path = typer.Option(..., help="Split file (Eigen format)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output .npz (sparse, no pickles)."),
    kitti_root: KittiRoot = None,
    object_root: ObjectRoot = None,
    gt_kind: GtKind = "forward",
):
    """Write the ground truth of a split to one file that any current NumPy reads."""
    check_output_file(out, "--out", [split], suffixes=(".npz",))
    frames = _frames(split, kitti_root, object_root, gt_kind)
    export_ground_truth(out, frames.entries, lambda i: frames.ground_truth(i)[0], _progress("export-gt"))
    console.print(f"wrote {len(frames)} ground-truth maps to {out}", markup=False)
