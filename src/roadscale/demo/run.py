"""The demo: predict, find the road, calibrate and evaluate every frame; then the figures and the report.

``run_demo(data, out)`` does the work on frames described by ``DemoData``
(``sources.synthetic_data`` or ``sources.kitti_data``) and writes into
``out``: ``report.md`` and ``report.html`` (the figures embedded),
``results.json`` (Table 1, run facts), ``per_frame.csv`` (every frame's scales
and errors), the figures as PNG, and ``cache/`` (each frame's evaluated
ground-truth and predicted values, which make a rerun resume and let anyone
recompute a row of the table). Every row comes from one pass of ``evaluate_kitti``
over the frames with the demo's declared rows (``evaluation.rows.DEMO_ROWS``).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..evaluation import EvalConfig
from ..evaluation.kitti_eval import ModelPredictions, evaluate_kitti
from ..evaluation.results import RowSummary
from ..evaluation.rows import DEMO_ROWS, ORACLE, ROAD
from ..io import write_bytes, write_json
from ..metrics import resize_prediction
from ..pretrained import load_shipped_depth_model, shipped_model_card, shipped_model_folder
from ..road_sources import RoadFrame
from . import figures
from .report import write_reports
from .sources import DemoData
from .video import demo_video

__all__ = ["run_demo", "DemoOutputs", "TABLE_ROWS"]

#: Table 1's rows in the demo, in order; "oracle" is the road method on the oracle road.
TABLE_ROWS = tuple(row.key for row in DEMO_ROWS)


@dataclass
class DemoOutputs:
    """What a demo run produced.

    Attributes:
        out: the output folder.
        rows: Table 1, row key -> its summary (labelled as the demo names its road sources).
        per_frame: one dict per frame (scales, reasons, per-row Abs Rel), as in per_frame.csv.
        paths: name -> file written ("markdown", "html", "json", "csv", figures).
        seconds: stage -> wall seconds.
    """

    out: Path
    rows: dict[str, RowSummary]
    per_frame: list[dict]
    paths: dict[str, Path]
    seconds: dict[str, float] = field(default_factory=dict)


class _RememberedPredictions:
    """Each frame's prediction computed once, though the evaluation and the figures both ask for it."""

    def __init__(self, source: ModelPredictions):
        self.source = source
        self._depth: dict[int, np.ndarray] = {}

    def identity(self) -> str:
        return self.source.identity()

    def depth(self, i: int) -> np.ndarray:
        if i not in self._depth:
            self._depth[i] = self.source.depth(i)
        return self._depth[i]


def _table(result, road_label: str, oracle_label: str) -> dict[str, RowSummary]:
    labels = {
        ROAD: f"(d) ours, road from the {road_label}",
        ORACLE: f"(d) ours, road from the {oracle_label}",
    }
    return {key: row.labelled(labels.get(key, row.label)) for key, row in result.rows.items()}


def _per_frame(result, data: DemoData) -> list[dict]:
    """The demo's per-frame table (``per_frame.csv``): the scales and errors its figures draw."""
    frames = []
    for i, a in enumerate(result.frames):
        road, oracle = a.calibrations[ROAD], a.calibrations[ORACLE]
        row = {
            "frame": i,
            "name": a.name,
            "true_scale": a.scales["gt_median"],
            "single_scale": result.gt_single_test_scale,
            "fixed_plane_scale": a.scales["fixed_plane"],
            "road_scale": a.method_scale(ROAD),
            "road_reason": road["reason"],
            "road_pitch_deg": road["pitch_deg"],
            "road_roll_deg": road["roll_deg"],
            "road_points": road["num_points"],
            "oracle_scale": a.method_scale(ORACLE),
            "oracle_reason": oracle["reason"],
            "gt_median_abs_rel": a.abs_rel["gt_median"],
            "road_abs_rel": a.abs_rel[ROAD],
            "oracle_abs_rel": a.abs_rel[ORACLE],
            "fixed_plane_abs_rel": a.abs_rel["fixed_plane"],
        }
        if data.true_plane is not None:
            row["true_plane_offset"] = data.true_plane(i)[1]  # the road under the window, metres
        frames.append(row)
    return frames


def _scale_figure(per_frame: list[dict], single_scale: float, data: DemoData) -> bytes:
    """The per-frame scale figure: the road's against the true (GT median) scale, and the errors."""
    return figures.scale_figure(
        [f["true_scale"] for f in per_frame],
        [f["road_scale"] for f in per_frame],
        [f["oracle_scale"] for f in per_frame],
        single_scale,
        data.road_label,
        data.oracle_label,
        {
            "per-frame GT median": [f["gt_median_abs_rel"] for f in per_frame],
            f"ours, {data.road_label}": [f["road_abs_rel"] for f in per_frame],
            f"ours, {data.oracle_label}": [f["oracle_abs_rel"] for f in per_frame],
            "fixed road plane": [f["fixed_plane_abs_rel"] for f in per_frame],
        },
        title="Per-frame scale: the road plane against the true (GT median) scale",
    )


def _pick_frame(per_frame: list[dict]) -> int:
    """The calibrated frame nearest the middle of the sequence (the middle one if none is)."""
    middle = len(per_frame) // 2
    ok = [i for i, f in enumerate(per_frame) if math.isfinite(f["road_scale"])]
    return min(ok, key=lambda i: abs(i - middle)) if ok else middle


def _figures(data: DemoData, preds, per_frame, single_scale, config: EvalConfig, i: int) -> dict[str, bytes]:
    frames = data.frames
    f = per_frame[i]
    image = frames.image(i)
    depth = preds.depth(i)
    shape = image.shape[:2]
    pred = resize_prediction(depth, shape)
    if data.dense_depth is not None:
        gt = data.dense_depth(i)
    else:
        gt = figures.dilate_sparse(frames.ground_truth(i)[0], 2)
    valid_gt = gt[(gt > 0) & np.isfinite(gt)]
    vmax = float(min(config.max_depth, np.percentile(valid_gt, 95))) if valid_gt.size else config.max_depth

    def scaled(scale):
        return np.clip(pred * scale, 0, config.max_depth) if math.isfinite(scale) else np.full(shape, np.nan)

    ours = f["road_scale"]
    panels = [
        ("raw output (scale 1, network units)", scaled(1.0)),
        (f"per-frame GT median scale ({f['true_scale']:.2f}, needs LiDAR)", scaled(f["true_scale"])),
        (f"single GT scale ({single_scale:.2f}, needs LiDAR)", scaled(single_scale)),
        (
            f"ours ({ours:.2f}, road plane, no LiDAR)" if math.isfinite(ours) else "ours (failed)",
            scaled(ours),
        ),
        ("ground truth" + (" (exact)" if data.dense_depth is not None else " (LiDAR, dilated)"), gt),
    ]
    out = {
        "qualitative": figures.qualitative_figure(
            image, panels, vmax, title=f"frame {i}: {f['name']} (colour scale 0-{vmax:.0f} m)"
        )
    }
    K = frames.calibration(i).K_for(depth.shape)
    mask = data.road.road_mask(RoadFrame(depth=depth, K=K, image=image, frames=frames, index=i))
    calibrator = config.calibrator()
    if mask is not None:
        calibration = calibrator.calibrate(depth, mask, K)
        plane = calibration.metric_plane
        if plane is not None:
            points = calibrator.road_points(depth, mask, K) * calibration.scale
            inliers = np.abs(plane.signed_distance(points)) <= 3.0 * max(plane.residual_scale, 1e-6)
            true_plane = data.true_plane(i) if data.true_plane is not None else None
            out["road_plane_3d"] = figures.road_plane_figure(
                points,
                plane.normal,
                plane.offset,
                inliers,
                true_plane,
                title=f"frame {i}: road points scaled by ours ({calibration.scale:.2f}); "
                f"pitch {calibration.pitch_deg:.2f} deg, roll {calibration.roll_deg:.2f} deg",
            )
    return out


def run_demo(
    data: DemoData,
    out: str | os.PathLike,
    depth_model=None,
    model_name: str = "",
    model_card: dict | None = None,
    progress: Callable | None = None,
    log: Callable[[str], None] = print,
    seconds: dict[str, float] | None = None,
) -> DemoOutputs:
    """Evaluate the depth model on ``data``'s frames with every scaling method and write the report.

    Args:
        data: frames and road sources (see ``roadscale.demo.sources``).
        out: output folder (created; a rerun reuses its per-frame cache).
        depth_model: a ``DepthModel``; default the model shipped in the package.
        model_name: how the report names the model.
        model_card: facts about the model for the report (the shipped model's ``model.json``).
        progress: wraps the per-frame iterators (e.g. tqdm with a description).
        log: where stage messages go.
        seconds: timings of earlier stages (e.g. rendering) to report with the demo's own.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seconds = dict(seconds or {})
    if depth_model is None:
        depth_model = load_shipped_depth_model()
        model_name = model_name or f"shipped {shipped_model_folder().name}"
        model_card = model_card or shipped_model_card()
    preds = _RememberedPredictions(ModelPredictions(depth_model, data.frames, model_name or "model"))
    config = EvalConfig(camera_height=data.camera_height, distances=(), laterals=())
    wrap = (lambda desc: lambda it: progress(it, desc)) if progress else (lambda desc: None)

    start = time.perf_counter()
    log(
        f"Table 1: road from the {data.road_label}, oracle road from the {data.oracle_label}, "
        f"{len(data.frames)} frames"
    )
    result = evaluate_kitti(
        data.frames,
        preds,
        {ROAD: data.road, ORACLE: data.oracle},
        config,
        cache_dir=out / "cache",
        progress=wrap("evaluate"),
        rows=DEMO_ROWS,
    )
    seconds["evaluate"] = time.perf_counter() - start

    start = time.perf_counter()
    rows = _table(result, data.road_label, data.oracle_label)
    per_frame = _per_frame(result, data)
    single = result.gt_single_test_scale
    log("drawing the figures")
    pngs = {"scale": _scale_figure(per_frame, single, data)}
    chosen = _pick_frame(per_frame)
    pngs.update(_figures(data, preds, per_frame, single, config, chosen))
    paths = {}
    for name, png in pngs.items():
        paths[name] = out / f"{name}.png"
        write_bytes(paths[name], png)
    seconds["figures"] = time.perf_counter() - start

    video = None
    if data.kind == "synthetic":  # the video path: the drive as an MP4 through predict
        start = time.perf_counter()
        log("the drive as a video through predict: metric-depth MP4")
        video = demo_video(data, out, depth_model)
        paths.update(video)
        seconds["video"] = time.perf_counter() - start

    failures = {"method": result.failures_by_row[ROAD], "oracle": result.failures_by_row[ORACLE]}
    facts = {
        "data": data.kind,
        "description": data.description,
        "frames": len(per_frame),
        "model": model_name,
        "model_card": model_card,
        "road_source": data.road_label,
        "oracle_road_source": data.oracle_label,
        "camera_height": data.camera_height,
        "window": {"max_lateral": config.max_lateral, "max_distance": config.max_distance},
        "single_scale": single,
        "qualitative_frame": chosen,
        "road_failures": failures,
        "seconds": {k: round(v, 2) for k, v in seconds.items()},
    }
    paths["json"] = out / "results.json"
    write_json(
        paths["json"], {"table1": {k: {"label": r.label, **r.as_dict()} for k, r in rows.items()}, **facts}
    )
    video_bytes = video["depth_video"].read_bytes() if video else None
    paths.update(write_reports(out, rows, per_frame, facts, pngs, video_bytes))
    return DemoOutputs(out=out, rows=rows, per_frame=per_frame, paths=paths, seconds=seconds)
