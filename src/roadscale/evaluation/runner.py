"""The evaluation loop: every scaling method on every frame, resumable, then the paper's tables.

Two stages. Per frame (cached, so an interrupted run resumes): the scale of
every method and of every ablation setting, and the frame's evaluated pixels
(ground truth and prediction on the evaluation mask). Then, over the cached
frames: the test-set single scale, the failure policy, and every row's errors.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TypedDict

import numpy as np

from ..calibration import Calibration, CalibrationKind, Reason, RoadCalibrator
from ..calibration.floors import DEFAULT_FLOOR, DEFAULT_JITTER
from ..calibration.frame import Frame
from ..errors import InputError
from ..io import atomic_open, write_json
from ..metrics import (
    DepthErrors,
    clamp_depth,
    compute_errors,
    evaluation_mask,
    resize_prediction,
)
from ..nominal import NOMINAL_CAMERA_HEIGHT, ROAD_MAX_DISTANCE, ROAD_MAX_LATERAL
from ..temporal import fuse_groups
from . import paper
from .results import EvalResult, FrameResult, RowSummary
from .rows import PAPER_ROWS, ROAD, Row

__all__ = [
    "EvalConfig",
    "FrameInputs",
    "FrameRecord",
    "evaluate_frames",
    "FAILURE_POLICIES",
]

FAILURE_POLICIES = ("none", "last", "median")
_CACHE_VERSION = 3


@dataclass(frozen=True)
class EvalConfig:
    """Options of an evaluation (the paper's protocol by default)."""

    camera_height: float = NOMINAL_CAMERA_HEIGHT
    max_distance: float = ROAD_MAX_DISTANCE
    max_lateral: float = ROAD_MAX_LATERAL
    fit_method: str = "lmeds"
    seed: int = 0
    min_points: int = 100
    distances: tuple[float, ...] = tuple(paper.ABLATION_DISTANCE)
    laterals: tuple[float, ...] = tuple(paper.ABLATION_LATERAL)
    train_scale: float | None = None
    on_failure: str = "none"
    interval_floor: float = DEFAULT_FLOOR
    #: the scale + shift row's floor (``calibration.floors``: measured per calibration kind; None:
    #: ``interval_floor``)
    shift_interval_floor: float | None = None
    fused_jitter: float = DEFAULT_JITTER
    min_depth: float = 1e-3
    max_depth: float = 80.0
    crop: str | None = "garg"
    #: the mounting the scale + shift row takes as the horizon (KITTI's camera: level)
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self):
        if self.on_failure not in FAILURE_POLICIES:
            raise InputError(f"on_failure must be one of {FAILURE_POLICIES}, got {self.on_failure!r}")

    def calibrator(self, max_distance=None, max_lateral=None, kind=CalibrationKind.SCALE) -> RoadCalibrator:
        return RoadCalibrator(
            kind=kind,
            expected_pitch_deg=self.pitch_deg,
            expected_roll_deg=self.roll_deg,
            camera_height=self.camera_height,
            max_distance=self.max_distance if max_distance is None else max_distance,
            max_lateral=self.max_lateral if max_lateral is None else max_lateral,
            method=self.fit_method,
            min_points=self.min_points,
            seed=self.seed,
            interval_floor=self._floor_of(kind),
        )

    def _floor_of(self, kind: CalibrationKind) -> float:
        if kind is CalibrationKind.SCALE_SHIFT and self.shift_interval_floor is not None:
            return self.shift_interval_floor
        return self.interval_floor

    def scaling_key(self) -> str:
        """Hash of what the per-frame scales depend on (not the failure policy or train scale)."""
        d = asdict(self)
        for k in ("train_scale", "on_failure"):
            d.pop(k)
        # The calibrator's full settings too, so that a changed default invalidates old caches.
        d["calibrator"] = repr(self.calibrator())
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


class FrameRecord(TypedDict, total=False):
    """One frame's cached stage result: per row key its calibration fields, plus the sweeps."""

    name: str
    sequence: str
    num_gt_pixels: int
    distance: dict[str, float]
    lateral: dict[str, float]


@dataclass
class FrameInputs:
    """What the loop needs for one frame (loaded lazily by the caller's ``load``).

    Attributes:
        road_masks: road-source name (``rows.ROAD``, ``rows.ORACLE``) -> (h, w) bool mask on the
            depth's grid, or None when that source has nothing for the frame.
        road_missing: road-source name -> the failure reason of a None mask (e.g. ``no_lidar``).
    """

    name: str
    sequence: str
    depth: np.ndarray
    K: np.ndarray
    gt_depth: np.ndarray
    road_masks: dict[str, np.ndarray | None] = field(default_factory=dict)
    road_missing: dict[str, str] = field(default_factory=dict)


def _calibration_record(cal: Calibration) -> dict:
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in cal.as_row().items()
    }


def _scale_of(record: dict) -> float:
    s = record.get("scale")
    return math.nan if s is None or not record.get("ok") else float(s)


def _frame_stage(
    inputs: FrameInputs, config: EvalConfig, rows: tuple[Row, ...]
) -> tuple[dict, np.ndarray, np.ndarray]:
    gt = np.asarray(inputs.gt_depth, dtype=np.float64)
    mask = evaluation_mask(gt, config.min_depth, config.max_depth, config.crop)
    pred_full = resize_prediction(inputs.depth, gt.shape)
    gt_values, pred_values = gt[mask], pred_full[mask]
    record: dict = {"name": inputs.name, "sequence": inputs.sequence, "num_gt_pixels": int(mask.sum())}
    frames = {}
    for row in rows:
        if row.estimator is None:
            continue
        road_mask = inputs.road_masks.get(row.road) if row.road is not None else None
        if row.road not in frames:
            frames[row.road] = Frame(depth=inputs.depth, K=inputs.K, road_mask=road_mask, gt_depth=gt)
        record[row.key] = _calibration_record(row.estimator(config).estimate(frames[row.road]))
        if row.road is not None and road_mask is None:
            record[row.key]["reason"] = inputs.road_missing.get(row.road, Reason.NO_ROAD_MASK)
    sweep_frame = frames.get(ROAD) or Frame(
        depth=inputs.depth, K=inputs.K, road_mask=inputs.road_masks.get(ROAD), gt_depth=gt
    )
    record["distance"] = {
        str(d): _scale_of(_calibration_record(config.calibrator(max_distance=d).estimate(sweep_frame)))
        for d in config.distances
    }
    record["lateral"] = {
        str(lat): _scale_of(_calibration_record(config.calibrator(max_lateral=lat).estimate(sweep_frame)))
        for lat in config.laterals
    }
    return record, gt_values.astype(np.float32), pred_values.astype(np.float32)


def _shift_of(record: dict) -> float:
    """A row's inverse-depth shift on a frame (1/m; 0 for a scale-only calibration)."""
    shift = record.get("shift")
    return 0.0 if shift is None or not record.get("ok") else float(shift)


def _errors(
    gt: np.ndarray, pred: np.ndarray, scale: float, config: EvalConfig, shift: float = 0.0
) -> DepthErrors | None:
    if not (math.isfinite(scale) and scale > 0) or gt.size == 0:
        return None
    metric = Calibration(scale=scale, ok=True, method="", shift=shift).metric_depth(pred)
    return compute_errors(gt.astype(np.float64), clamp_depth(metric, config.min_depth, config.max_depth))


def _apply_policy(scales: list[float], sequences: list[str], policy: str) -> list[float]:
    """Fill failed (NaN) scales: 'none' keeps them, 'last' uses the last good one, 'median' the sequence's."""
    if policy == "none":
        return list(scales)
    out = list(scales)
    if policy == "last":
        last = math.nan
        for i, s in enumerate(scales):
            if math.isfinite(s):
                last = s
            else:
                out[i] = last
        return out
    by_seq: dict[str, list[float]] = {}
    for s, q in zip(scales, sequences, strict=True):
        if math.isfinite(s):
            by_seq.setdefault(q, []).append(s)
    return [
        s if math.isfinite(s) else float(np.median(by_seq[q])) if q in by_seq else math.nan
        for s, q in zip(scales, sequences, strict=True)
    ]


class _FrameCache:
    """Per-frame results on disk: ``<dir>/<name>.json`` + ``<name>.npz``, written atomically."""

    def __init__(self, folder: Path | None):
        self.folder = folder
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)

    def load(self, name: str, key: str):
        if self.folder is None:
            return None
        jpath, npath = self.folder / f"{name}.json", self.folder / f"{name}.npz"
        if not (jpath.is_file() and npath.is_file()):
            return None
        try:
            record = json.loads(jpath.read_text())
            if record.get("_key") != key:
                return None
            with np.load(npath) as data:
                return record, data["gt"], data["pred"]
        except (ValueError, OSError, KeyError):
            return None  # a damaged entry is recomputed

    def store(self, name: str, record: dict, gt: np.ndarray, pred: np.ndarray, key: str) -> None:
        if self.folder is None:
            return
        with atomic_open(self.folder / f"{name}.npz", "wb") as f:
            np.savez(f, gt=gt, pred=pred)
        write_json(self.folder / f"{name}.json", {**record, "_key": key})


def evaluate_frames(
    names: list[str],
    load: Callable[[int], FrameInputs],
    config: EvalConfig,
    cache_dir: str | Path | None = None,
    cache_key: str = "",
    progress: Callable[[Iterable], Iterable] | None = None,
    frame_key: Callable[[int], str] | None = None,
    rows: tuple[Row, ...] = PAPER_ROWS,
    only: Sequence[int] | None = None,
) -> EvalResult | None:
    """Run every method on every frame and build Table 1 and the two ablations.

    Args:
        names: unique frame names, in split order.
        load: ``load(i)`` returns the ``FrameInputs`` of frame i (only called
            for frames not found in the cache).
        config: the options.
        cache_dir: per-frame results are kept here; a rerun with the same
            inputs and options resumes from them.
        cache_key: identifies the inputs (predictions, masks, ground truth).
        progress: wraps the frame iterator (e.g. tqdm).
        frame_key: ``frame_key(i)`` identifies frame i's own input files by content; a cached
            frame is reused only when it is unchanged.
        rows: the rows to compute (``rows.PAPER_ROWS``, ``rows.DEMO_ROWS``), all in one pass.
        only: compute and cache just these frames and return None (a worker of a distributed
            evaluation fills its share of the cache; a last pass over every frame builds the tables).
    """
    if len(set(names)) != len(names):
        raise InputError("frame names must be unique")
    if any(r.set_scale == "test" for r in rows) and not any(r.key == "gt_median" for r in rows):
        raise InputError("a GT single scale (test set) row needs the gt_median row")
    row_keys = ",".join(r.key for r in rows)
    key = hashlib.sha256(
        f"{_CACHE_VERSION}|{config.scaling_key()}|{row_keys}|{cache_key}".encode()
    ).hexdigest()[:20]
    cache = _FrameCache(Path(cache_dir) if cache_dir is not None else None)
    records, arrays = [], []
    indices = range(len(names)) if only is None else list(only)
    iterator = indices if progress is None else progress(indices)
    for i in iterator:
        frame_id = key if frame_key is None else f"{key}|{frame_key(i)}"
        cached = cache.load(names[i], frame_id)
        if cached is None:
            record, gt, pred = _frame_stage(load(i), config, rows)
            cache.store(names[i], record, gt, pred, frame_id)
        else:
            record, gt, pred = cached
        if only is None:
            records.append(record)
            arrays.append((gt, pred))
    return None if only is not None else _build_result(names, records, arrays, config, rows)


def _build_result(names, records, arrays, config: EvalConfig, rows: tuple[Row, ...]) -> EvalResult:
    sequences = [r["sequence"] for r in records]
    single_test = _single_test_scale(records, rows)
    row_scales, fused = _row_scales(records, sequences, config, rows, single_test)
    table: dict[str, RowSummary] = {}
    per_row_errors: dict[str, list[DepthErrors | None]] = {}
    for row in rows:
        if row.key in row_scales:
            shifts = _row_shifts(records, sequences, config, row)
            per_row_errors[row.key] = _frame_errors(arrays, row_scales[row.key], config, shifts)
            table[row.key] = RowSummary.of(per_row_errors[row.key], row.label, row.paper)

    def sweep(key: str, values) -> dict[float, RowSummary]:
        out = {}
        for v in values:
            raw = [r[key][str(v)] for r in records]
            scales = [math.nan if s is None else float(s) for s in raw]  # JSON keeps NaN as null
            scales = _apply_policy(scales, sequences, config.on_failure)
            out[v] = RowSummary.of(_frame_errors(arrays, scales, config))
        return out

    methods = [r for r in rows if r.estimator is not None and r.kind == "method"]
    return EvalResult(
        config=config,
        names=list(names),
        sequences=sequences,
        frames=_frame_results(records, rows, row_scales, fused, per_row_errors),
        rows=table,
        ablation_distance=sweep("distance", config.distances),
        ablation_lateral=sweep("lateral", config.laterals),
        gt_single_test_scale=single_test,
        failures_by_row={row.key: _failure_counts(records, row.key) for row in methods},
    )


def _single_test_scale(records: list[dict], rows: tuple[Row, ...]) -> float:
    """The paper's GT single scale of the test set: the median of the per-frame GT-median scales."""
    if not any(r.key == "gt_median" for r in rows):
        return math.nan
    finite = [s for s in (_scale_of(r["gt_median"]) for r in records) if math.isfinite(s)]
    return float(np.median(finite)) if finite else math.nan


def _row_scales(records, sequences, config: EvalConfig, rows, single_test: float) -> tuple[dict, dict]:
    """Each row's scale on every frame ({key: [scale]}), and the sequence rows' fused results."""
    set_scales = {"one": 1.0, "train": config.train_scale or math.nan, "test": single_test}
    row_scales: dict[str, list[float]] = {}
    fused: dict[str, list] = {}
    for row in rows:
        if row.fuse is not None:
            fused[row.key] = fuse_groups(
                [r[row.fuse] for r in records], sequences, row.fuse_mode, jitter=config.fused_jitter
            )
            row_scales[row.key] = [f.scale for f in fused[row.key]]
        elif row.set_scale is not None:
            if row.set_scale == "train" and not config.train_scale:
                continue  # no training-set scale given: the row is left out
            row_scales[row.key] = [set_scales[row.set_scale]] * len(records)
        else:
            scales = [_scale_of(r[row.key]) for r in records]
            row_scales[row.key] = (
                _apply_policy(scales, sequences, config.on_failure) if row.fill_failures else scales
            )
    return row_scales, fused


def _row_shifts(records, sequences, config: EvalConfig, row: Row) -> list[float] | None:
    """A per-frame row's inverse-depth shifts (failed frames filled as its scales are), or None when
    the row has none (a scale-only, set-level or sequence row)."""
    if row.estimator is None or row.fuse is not None or row.set_scale is not None:
        return None
    shifts = [_shift_of(r[row.key]) for r in records]
    if not any(shifts):
        return None
    if not row.fill_failures:
        return shifts
    marked = [s if r[row.key]["ok"] else math.nan for s, r in zip(shifts, records, strict=True)]
    return [0.0 if math.isnan(s) else s for s in _apply_policy(marked, sequences, config.on_failure)]


def _frame_errors(
    arrays, scales: list[float], config: EvalConfig, shifts: list[float] | None = None
) -> list[DepthErrors | None]:
    shifts = shifts or [0.0] * len(scales)
    return [_errors(gt, pred, s, config, b) for (gt, pred), s, b in zip(arrays, scales, shifts, strict=True)]


def _failure_counts(records: list[dict], key: str) -> dict[str, int]:
    """How many frames of a method's row got no scale, by reason."""
    counts: dict[str, int] = {}
    for r in records:
        if not r[key]["ok"]:
            counts[r[key]["reason"]] = counts.get(r[key]["reason"], 0) + 1
    return counts


def _frame_results(records, rows, row_scales, fused, per_row_errors) -> list[FrameResult]:
    """Each frame's result: every row's scale, calibration, fused scale and Abs Rel on it."""
    per_frame_rows = [r for r in rows if r.estimator is not None]
    sequence_rows = [r for r in rows if r.fuse is not None]
    by_kind = {k: [r for r in per_frame_rows if r.kind == k] for k in ("reference", "baseline", "method")}
    error_rows = by_kind["reference"] + by_kind["method"] + sequence_rows + by_kind["baseline"]
    frames = []
    own_scale_rows = by_kind["reference"] + by_kind["baseline"]
    for i, r in enumerate(records):
        errors = {row.key: per_row_errors[row.key][i] for row in error_rows if row.key in per_row_errors}
        frames.append(
            FrameResult(
                name=r["name"],
                sequence=r["sequence"],
                num_gt_pixels=r["num_gt_pixels"],
                scales={row.key: _scale_of(r[row.key]) for row in own_scale_rows},
                calibrations={
                    row.key: {k: v for k, v in r[row.key].items() if k != "method"}
                    for row in by_kind["method"]
                },
                scales_used={row.key: row_scales[row.key][i] for row in by_kind["method"]},
                fused={row.key: fused[row.key][i] for row in sequence_rows},
                abs_rel={k: math.nan if e is None else float(e.abs_rel) for k, e in errors.items()},
            )
        )
    return frames


def _without_method(calibration: dict) -> dict:
    return {k: v for k, v in calibration.items() if k != "method"}
