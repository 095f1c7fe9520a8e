"""``roadscale predict`` as a library: images and videos -> per-frame metric depth files and a table,
resumable.

Output layout of a run folder (README, "Command line"):

    manifest.json        what the run was made with (models by SHA-256, road source, options)
    frames.jsonl         one line per finished frame, keyed by its input (path, SHA-256, index, camera)
    depth/NAME.npy       float32 metres (only for calibrated frames), at the input's resolution
                         (NaN outside the network's window) or on the network's grid
    depth/NAME.png       KITTI 16-bit, metres x 256 (0: no depth)
    vis/NAME.png         colour-mapped inverse depth (network grid)
    road/NAME.png        the road mask used (network grid)
    pointcloud/NAME.ply  coloured metric points (network grid), with ``pointcloud_every``
    panels/NAME.jpg      the frames of ``--video-out`` (kept so a resumed run can rebuild it)
    calibration.csv/.json  one row per frame, in input order
"""

from __future__ import annotations

import csv
import io
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from PIL import Image

from ..calibration.floors import DEFAULT_JITTER, widened
from ..camera import Camera
from ..camera.bonnet import StaticBottomBand
from ..errors import InputError
from ..io import colorize, save_npy, write_bytes, write_depth_png16, write_json, write_png, write_text
from ..io.bag import write_depth_mcap
from ..io.depth_panel import depth_panel
from ..io.pointcloud import depth_to_points, read_ply, write_ply
from ..io.run_folder import RunFolder
from ..io.video import write_mp4
from ..pipeline import StageTimer, road_schedule
from ..temporal import SEQUENCE_MODES, fuse_groups
from .inputs import FrameItem

__all__ = [
    "PredictOptions",
    "PredictOutputs",
    "run_predict",
    "write_tables",
    "add_fused_scales",
    "ROW_FIELDS",
    "FUSED_FIELDS",
    "LIVE_FIELDS",
    "PREDICT_OUTPUTS",
]

ROW_FIELDS = (
    "frame",
    "image",
    "frame_index",
    "timestamp",
    "camera",
    "ok",
    "reason",
    "scale",
    "scale_low",
    "scale_high",
    "calibration",
    "shift",
    "shift_std",
    "pitch_deg",
    "roll_deg",
    "num_points",
    "inlier_ratio",
    "normal_x",
    "normal_y",
    "normal_z",
    "offset",
)
#: The columns ``--temporal`` adds (the sequence-level scale, ``roadscale.temporal``).
FUSED_FIELDS = ("fused_scale", "fused_scale_low", "fused_scale_high", "fused_flag")
#: The columns a live stream's frames add (``io.live``): frames the stream dropped before this one
#: (latest frame wins), and milliseconds from its decode to its files written and logged.
LIVE_FIELDS = ("dropped_before", "latency_ms")
#: What a predict run writes in its folder (``--overwrite`` removes these first).
PREDICT_OUTPUTS = ("depth", "vis", "road", "pointcloud", "panels", "calibration.csv", "calibration.json")
OUTPUT_GRIDS = ("input", "network")
#: The per-frame files ``--outputs`` chooses among: metric depth as .npy (``depth``) and as KITTI's
#: 16-bit PNG (``png``), the colour-mapped disparity (``vis``), the road mask (``road``). The point
#: clouds and the video have options of their own (``--pointcloud``, ``--video-out``).
FRAME_FILES = ("depth", "png", "vis", "road")
#: The PLY's default range, metres: KITTI's evaluation cap (``metrics``), beyond which the sky is.
POINTCLOUD_MAX_DEPTH = 80.0
#: ``--temporal``: no sequence-level scale, or one of ``temporal.SEQUENCE_MODES``.
TEMPORAL_CHOICES = ("none", *SEQUENCE_MODES)


@dataclass(frozen=True)
class PredictOptions:
    """What ``run_predict`` writes.

    Attributes:
        output_grid: "input" (metric depth at the input image's resolution) or "network".
        pointcloud_every: write a PLY for every Nth frame (0: none).
        panels: write the ``--video-out`` frame of each frame (``panels/NAME.jpg``).
        batch_size: frames per network call (consecutive frames of one camera).
        temporal: "none", or "online"/"offline" to add each frame's sequence-level scale.
        fused_jitter: the sequence-level intervals' jitter (``temporal.ScaleTracker``).
        pointcloud_max_depth: metres; points farther are left out of the PLY (the sky, and
            depth the network cannot tell apart there; KITTI's evaluation cap).
        files: which of ``FRAME_FILES`` each frame writes (all by default; none: only the tables,
            the point clouds and the video asked for, with no per-frame picture work).
        road_every: the road source runs on every Nth frame of a sequence within a batch
            (``pipeline.road_schedule``); the frames between take its mask, their scale still
            calibrated on their own depth. 1: every frame.
        refind: ``--road-every auto``: a frame on a held road mask that calibrates badly finds its own
            road (``pipeline.STALE_INLIER_SHARE``).
        latest_frame: a live stream's run: one frame a batch, no frame waiting in a queue for the
            networks (the source drops frames instead, ``io.live``), ``road_every`` counted across
            batches, and each row's ``LIVE_FIELDS``.
    """

    output_grid: str = "input"
    pointcloud_every: int = 0
    panels: bool = False
    batch_size: int = 4
    temporal: str = "none"
    fused_jitter: float = DEFAULT_JITTER
    pointcloud_max_depth: float = POINTCLOUD_MAX_DEPTH
    files: tuple[str, ...] = FRAME_FILES
    road_every: int = 1
    refind: bool = False
    latest_frame: bool = False

    def settings(self) -> dict:
        """The options that change a frame's files (a resumed run must match them)."""
        settings = {
            "output_grid": self.output_grid,
            "pointcloud_every": self.pointcloud_every,
            "panels": self.panels,
            "batch_size": self.batch_size,
        }
        if self.pointcloud_every and self.pointcloud_max_depth != POINTCLOUD_MAX_DEPTH:
            settings["pointcloud_max_depth"] = self.pointcloud_max_depth  # older manifests still resume
        if tuple(self.files) != FRAME_FILES:
            settings["files"] = list(self.files)
        if self.road_every != 1:
            settings["road_every"] = self.road_every
        if self.refind:
            settings["road_refind"] = True
        return settings


@dataclass
class PredictOutputs:
    """What ``run_predict`` did: one row per frame (input order), and how many frames it computed.

    ``static_bands``: per sequence (a folder's images, a video) whose camera has no
    ``bonnet_row``, the row where a band along the bottom of its frames hardly changed while the
    road above it did (``camera.bonnet.StaticBottomBand``: the car's own bonnet, most likely).
    """

    rows: list[dict]
    computed: int
    reused: int
    static_bands: dict[str, int] = field(default_factory=dict)


def _frame_row(item: FrameItem, result) -> dict:
    where = {"frame": item.name, "image": str(item.path), "frame_index": item.index}
    row = {**where, "timestamp": item.timestamp, "camera": item.camera.name, **result.calibration.as_row()}
    row.pop("method")
    if item.captured is not None:
        row["dropped_before"] = item.dropped_before  # latency_ms: the writer's, once the files are out
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}


def _write_frame(out: Path, item: FrameItem, ordinal: int, result, options: PredictOptions) -> None:
    name = item.name
    files = options.files
    depth_npy, depth_png = out / "depth" / f"{name}.npy", out / "depth" / f"{name}.png"
    metric = None
    if "depth" in files or "png" in files:
        metric = result.metric_depth_at_input() if options.output_grid == "input" else result.metric_depth
    # Per-frame files are many: atomic renames without an fsync each (see io.atomic_open); the
    # log line that makes a frame count is written after them. A frame redone without a scale
    # must not keep an earlier run's depth.
    if "depth" in files:
        if metric is not None:
            save_npy(depth_npy, metric.astype(np.float32), durable=False)
        else:
            depth_npy.unlink(missing_ok=True)
    if "png" in files:
        if metric is not None:
            write_depth_png16(depth_png, metric, durable=False)
        else:
            depth_png.unlink(missing_ok=True)
    if "vis" in files:
        write_png(out / "vis" / f"{name}.png", _disparity_picture(result), durable=False)
    if "road" in files:
        write_png(out / "road" / f"{name}.png", result.road_mask, durable=False)
    ply = out / "pointcloud" / f"{name}.ply"
    if (
        options.pointcloud_every
        and ordinal % options.pointcloud_every == 0
        and result.metric_depth is not None
    ):
        points = depth_to_points(result.metric_depth, result.K, result.image, options.pointcloud_max_depth)
        write_ply(ply, *points)
    else:
        ply.unlink(missing_ok=True)
    if options.panels:
        cal = result.calibration
        label = f"{item.timestamp:.2f} s" if item.timestamp is not None else name
        panel = depth_panel(
            result.image,
            result.metric_depth,
            result.relative_depth,
            label,
            cal.scale,
            cal.pitch_deg,
            cal.roll_deg,
            str(cal.reason),
        )
        write_bytes(out / "panels" / f"{name}.jpg", _jpeg(panel), durable=False)


def _disparity_picture(result) -> np.ndarray:
    """``vis/``: the network's disparity on its grid, black where it has no depth (padding, the
    car's bonnet): a picture must not show colours for pixels that have no depth."""
    disparity = result.disparity
    if result.view is not None:
        valid = result.view.valid_grid()
        if not valid.all():
            disparity = np.where(valid, disparity, np.nan)
    return colorize(disparity)


def _jpeg(rgb: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="JPEG", quality=92)
    return buffer.getvalue()


def add_fused_scales(
    rows: list[dict], groups: list[str], mode: str, jitter: float | Mapping[str, float] = DEFAULT_JITTER
) -> list[dict]:
    """The rows with the sequence-level scale of each frame (``FUSED_FIELDS``).

    ``groups``: each row's sequence (a folder's images, a video's frames); ``mode`` "online"
    (causal, ``temporal.ScaleTracker``) or "offline" (``temporal.smooth_scales``); ``jitter``: the
    network's, or each sequence's.
    """
    out = [dict(r) for r in rows]
    for row, f in zip(out, fuse_groups(rows, groups, mode, jitter), strict=True):
        values = zip(FUSED_FIELDS[:3], (f.scale, f.scale_low, f.scale_high), strict=True)
        row.update({k: (v if np.isfinite(v) else None) for k, v in values}, fused_flag=f.flag)
    return out


def write_tables(out: Path, rows: list[dict]) -> None:
    """``calibration.csv`` (quoted where needed) and ``calibration.json``."""
    fields = ROW_FIELDS + (FUSED_FIELDS if rows and "fused_flag" in rows[0] else ())
    fields += LIVE_FIELDS if rows and "dropped_before" in rows[0] else ()
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row.get(k) for k in fields})
    write_text(out / "calibration.csv", buffer.getvalue())
    write_json(out / "calibration.json", rows)


def _batches(items: Iterable[FrameItem], size: int) -> Iterator[list[FrameItem]]:
    """Consecutive frames of one sequence (a folder's images, a video), at most ``size`` a batch.

    A batch never spans two sequences, so a sequence's numbers do not depend on what came before
    it: a run over several videos gives each the rows a run over it alone gives (and a
    distributed run, one video a worker, the rows of a single process).
    """
    batch: list[FrameItem] = []
    for item in items:
        if batch and item.group != batch[0].group:
            yield batch
            batch = []
        batch.append(item)
        if len(batch) == size:  # now, not when the next frame comes: a stream may pause or fail
            yield batch
            batch = []
    if batch:
        yield batch


class FrameSink(Protocol):
    """Something a run streams its frames to as they come (a Rerun recording: ``runs.job``), beside
    the run folder's files. ``computed`` is called from the writer thread after a frame's files are
    written, ``reused`` for a frame an earlier run computed (only its row is at hand)."""

    def computed(self, item: FrameItem, ordinal: int, result, row: dict) -> None: ...

    def reused(self, item: FrameItem, ordinal: int, row: dict) -> None: ...


def run_predict(
    items: Iterable[FrameItem],
    run: RunFolder,
    pipeline_for: Callable[[Camera], object],
    options: PredictOptions = PredictOptions(),  # noqa: B008 (frozen)
    progress: Callable | None = None,
    total: int | None = None,
    timer=None,
    sinks: tuple[FrameSink, ...] = (),
) -> PredictOutputs:
    """Run every frame through its camera's pipeline into ``run``'s folder, reusing logged frames.

    Three stages overlap: a reader thread decodes or reads the frames and prepares them for the
    network (framing, one resize), the calling thread runs the networks and the calibration,
    and a writer thread writes each frame's files and then logs it, so that writing never
    blocks the networks (the queues between them hold a few batches: memory stays bounded).

    Args:
        items: the frames (``runs.inputs.iter_frames``), consumed once, in order.
        run: the open ``RunFolder``.
        pipeline_for: ``pipeline_for(camera)`` gives the ``MetricDepthPipeline`` of that camera.
        options: outputs and batching (``PredictOptions``).
        progress: ``progress(total)`` -> a context manager with ``update(n)`` (e.g. tqdm).
        total: the number of frames expected (for the progress bar), or None.
        timer: a ``pipeline.StageTimer`` to sum the reader's and the writer's seconds in.
        sinks: ``FrameSink``s told of every frame, in the writer thread.
    """
    stages = _Stages(run, pipeline_for, options, timer or StageTimer(), sinks)
    rows: list[dict] = []
    groups: list[str] = []
    keys: list[str] = []
    computed = 0
    threads = [
        threading.Thread(target=stages.reader, args=(items,), daemon=True),
        threading.Thread(target=stages.writer, daemon=True),
    ]
    for thread in threads:
        thread.start()
    bar = progress(total) if progress else _NullBar()
    try:
        with bar:
            for batch, prepared in stages.batches():
                if prepared is not None:
                    computed += stages.compute(batch, prepared, rows)
                else:
                    stages.reuse(batch, rows)
                groups += [item.group for item in batch]
                keys += [item.key for item in batch]
                bar.update(len(batch))
    finally:
        stages.stop.set()
        stages.writes.put(None)  # the frames already computed are written and logged before we return
        threads[1].join()
        # The reader stops at its next hand-over (stop is set); a process must not exit while it is
        # still inside a decoder's or OpenCV's native threads (that aborted a run on a full disk).
        threads[0].join()
    if stages.failures:
        raise stages.failures[0]
    # A camera far from the training camera puts the same bias on every frame of its sequence: the
    # sequence's jitter widens as its frames' floor does (``DomainGap.interval_widening``).
    jitters = {
        group: widened(options.fused_jitter, stages.pipeline(camera).domain_gap.interval_widening)
        for group, camera in (stages.cameras.items() if options.temporal != "none" else ())
    }
    return _finish(run, rows, groups, keys, options, stages.bands, computed, jitters)


class _Stages:
    """What run_predict's three stages share: the reader thread (frames read and prepared for the
    network), the calling thread (networks and calibration) and the writer thread (files, then the
    log), with the bounded queues between them."""

    def __init__(self, run: RunFolder, pipeline_for, options: PredictOptions, timer, sinks) -> None:
        self.run, self.options, self.timer, self.sinks = run, options, timer, sinks
        self._pipeline_for = pipeline_for
        self._lock = threading.Lock()
        # Reuse a logged frame only if its files are still its own: the last frame logged under a
        # name owns that name's files.
        self.owner = {entry["name"]: key for key, entry in run.finished().items()}
        # Per sequence, its camera and its first frames' static-band finder (a reused batch adds none).
        self.bands: dict[str, tuple[Camera, StaticBottomBand]] = {}
        self.cameras: dict[str, Camera] = {}  # each sequence's camera
        self.stop = threading.Event()
        # A live frame waits for the networks behind one frame at most; files' batches queue two.
        self.work: queue.Queue = queue.Queue(maxsize=1 if options.latest_frame else 2)
        self._since: dict[str, int] = {}  # live runs: frames of each sequence since its road ran
        self.writes: queue.Queue = queue.Queue(maxsize=8)
        self.failures: list[BaseException] = []

    def pipeline(self, camera: Camera):
        with self._lock:
            return self._pipeline_for(camera)

    def _put(self, q: queue.Queue, value) -> bool:
        while not self.stop.is_set():
            try:
                q.put(value, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _prepare(self, batch: list[FrameItem]) -> dict | None:
        """Camera -> (its members' indices in the batch, their prepared windows); None when every
        frame of the batch was computed by an earlier run."""
        if all(self.owner.get(item.name) == item.key for item in batch):
            return None
        by_camera: dict[Camera, list[int]] = {}
        for i, item in enumerate(batch):
            by_camera.setdefault(item.camera, []).append(i)
        prepared = {}
        with self.timer("read and prepare"):
            for camera, members in by_camera.items():
                schedule = None
                if self.options.road_every > 1:
                    schedule = self._road_schedule([batch[i].group for i in members])
                frames = [batch[i].load() for i in members]
                batch = self.pipeline(camera).prepare_batch(frames, schedule, refind=self.options.refind)
                prepared[camera] = members, batch
        return prepared

    def _road_schedule(self, groups: list[str]) -> list[bool]:
        """``pipeline.road_schedule`` of a batch; a live run's counts on from the batch before (its
        batches are one frame each, and it is never resumed)."""
        every = self.options.road_every
        if not self.options.latest_frame:
            return road_schedule(groups, every)
        flags = []
        for group in groups:
            since = self._since.get(group, -1) + 1
            flags.append(since % every == 0)
            self._since[group] = since
        return flags

    def _look_for_bonnets(self, batch: list[FrameItem]) -> None:
        for item in batch:
            if item.rgb is not None and item.camera.bonnet_row is None:
                band = self.bands.setdefault(item.group, (item.camera, StaticBottomBand()))[1]
                if band.pairs < band.max_pairs:
                    band.update(item.rgb)
            item.rgb = None  # bounded memory: the prepared windows are all a batch keeps

    def reader(self, items: Iterable[FrameItem]) -> None:
        # Batches are fixed slices of the frame stream, and a batch is computed whole or not at
        # all: the network's output depends on a batch's make-up in the last bit, so a resumed run
        # recomputes an interrupted batch entirely and its files match an uninterrupted run's.
        names: set[str] = set()
        try:
            for batch in _batches(items, self.options.batch_size):
                for item in batch:
                    if item.name in names:
                        raise InputError(f"{item.path}: two frames would both be written as {item.name!r}")
                    names.add(item.name)
                    self.cameras.setdefault(item.group, item.camera)
                prepared = self._prepare(batch)
                self._look_for_bonnets(batch)
                if not self._put(self.work, (batch, prepared)):
                    return
        except BaseException as exc:  # handed to the calling thread, which raises it
            self._put(self.work, exc)
            return
        self._put(self.work, None)

    def writer(self) -> None:
        while True:
            job = self.writes.get()
            if job is None:
                return
            if self.failures:
                continue  # after a failed write nothing more is logged; drain the queue
            item, ordinal, result, row = job
            try:
                if result is None:  # a frame an earlier run computed: only the sinks hear of it
                    for sink in self.sinks:
                        sink.reused(item, ordinal, row)
                    continue
                with self.timer("write"):
                    _write_frame(self.run.path, item, ordinal, result, self.options)
                    for sink in self.sinks:
                        sink.computed(item, ordinal, result, row)
                if item.captured is not None:
                    row["latency_ms"] = round(1000.0 * (time.monotonic() - item.captured), 1)
                self.run.record(item.key, {"name": item.name, "input": str(item.path), "row": row})
            except BaseException as exc:
                self.failures.append(exc)

    def batches(self) -> Iterator[tuple[list[FrameItem], dict | None]]:
        """The reader's batches, in order; its error, or the writer's, raised here."""
        while True:
            job = self.work.get()
            if job is None:
                return
            if isinstance(job, BaseException):
                raise job
            if self.failures:
                raise self.failures[0]
            yield job

    def compute(self, batch: list[FrameItem], prepared: dict, rows: list[dict]) -> int:
        """Run a prepared batch's networks and calibration; its rows appended, its files queued."""
        results: dict[int, object] = {}
        for camera, (members, ready) in prepared.items():
            results.update(zip(members, self.pipeline(camera).run_prepared(ready), strict=True))
        for i, item in enumerate(batch):
            row = _frame_row(item, results[i])
            self.writes.put((item, len(rows), results[i], row))
            rows.append(row)
        return len(batch)

    def reuse(self, batch: list[FrameItem], rows: list[dict]) -> None:
        """A batch an earlier run computed: its logged rows (the sinks still hear of each frame)."""
        for item in batch:
            row = self.run.entry(item.key)["row"] | {"frame": item.name, "image": str(item.path)}
            if self.sinks:
                self.writes.put((item, len(rows), None, row))
            rows.append(row)


def _finish(
    run: RunFolder,
    rows,
    groups,
    keys,
    options: PredictOptions,
    bands,
    computed: int,
    jitters: dict[str, float],
) -> PredictOutputs:
    """A run's tables (with the sequence-level scales asked for, ``jitters`` each sequence's), its
    compacted log, and the static bottom bands found (``camera.bonnet``)."""
    if not rows:
        raise InputError("no frames to process")
    run.compact(keys)  # the log of a finished run is the same whatever interrupted it
    if options.temporal != "none":
        rows = add_fused_scales(rows, groups, options.temporal, jitters)
    write_tables(run.path, rows)
    static: dict[str, int] = {}
    for group, (camera, finder) in bands.items():
        first_row = finder.row()
        if first_row is not None and first_row > camera.horizon_row():
            static[group] = first_row
    return PredictOutputs(rows=rows, computed=computed, reused=len(rows) - computed, static_bands=static)


def write_mcap(out: Path, rows: list[dict], mcap_path: Path, K_of: Callable[[dict], np.ndarray]) -> int:
    """``--mcap-out``: the frames' metric depth (``depth/NAME.npy``), their grid's K (``K_of(row)``),
    calibration rows and point clouds (``pointcloud/NAME.ply``: the frames ``--pointcloud`` wrote), in
    row order, as one MCAP file (``io.bag.write_depth_mcap``). A frame's time is its ``timestamp``
    (a video's seconds, a bag's header stamp), else its place in the run at 10 a second."""

    def frames():
        for ordinal, row in enumerate(rows):
            path = out / "depth" / f"{row['frame']}.npy"
            depth = np.load(path) if row["ok"] and path.is_file() else None
            stamp = row.get("timestamp")
            stamp = ordinal / 10.0 if stamp in (None, "") else float(stamp)
            clean = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
            ply = out / "pointcloud" / f"{row['frame']}.ply"
            yield stamp, depth, K_of(row), clean, read_ply(ply) if row["ok"] and ply.is_file() else None

    return write_depth_mcap(mcap_path, frames())


def write_video(out: Path, rows: list[dict], video_path: Path, fps: float) -> int:
    """``--video-out``: the frames' panels (``panels/NAME.jpg``), in row order, as one MP4."""

    def frames():
        for row in rows:
            with Image.open(out / "panels" / f"{row['frame']}.jpg") as image:
                yield np.asarray(image.convert("RGB"))

    return write_mp4(video_path, frames(), fps)


class _NullBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int) -> None:
        pass
