"""Frame in, metres out: ``MetricDepthStream`` for a robotics loop (one camera, frames in order).

Each call takes one RGB frame and returns its metric depth with the scale, its interval, the road's
pitch and roll, and the sequence-level scale (``temporal.ScaleTracker``, causal) for frames the road
alone cannot calibrate. The road source runs on every ``road_every``-th frame (``predict
--road-every``'s schedule, across calls); the frames between take its mask, each calibrated on its
own depth. A frame whose held mask fails to calibrate makes the next frame run the road source:
a lane change or a car cutting in must not keep a stale road.

    stream = MetricDepthStream(camera, road_every=4)
    for rgb in frames:
        frame = stream(rgb)
        frame.metric_depth  # (h, w) metres on the network's grid, None without a scale
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from .calibration.floors import resolve_interval
from .calibration.result import resolve_calibration
from .camera import Camera
from .errors import InputError
from .road_sources import road_source_from_spec
from .runs.stack import Stack
from .temporal import ScaleTracker
from .validation import check_number

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["MetricDepthStream", "StreamFrame"]


@dataclass(frozen=True)
class StreamFrame:
    """One frame of a ``MetricDepthStream``.

    Attributes:
        index: the frame's place in the stream (0, 1, ...).
        timestamp: what the caller passed (seconds), or None.
        metric_depth: (h, w) float metres on the network's grid (NaN off the image), or None when
            the frame got no scale.
        scale, scale_low, scale_high: the frame's own road scale and its 90% interval (NaN: none).
        pitch_deg, roll_deg: the road plane's, as the calibration's (NaN: none).
        ok, reason: whether the frame got its own scale, and why not (``calibration.Reason``).
        road_ran: whether the road source ran on this frame (else it took the held mask).
        fused_scale, fused_low, fused_high: the sequence-level scale and interval (NaN before the
            first calibrated frame).
        result: the pipeline's ``FrameResult`` (the disparity, the road mask, the grid's K, ...).
    """

    index: int
    timestamp: float | None
    metric_depth: np.ndarray | None
    scale: float
    scale_low: float
    scale_high: float
    pitch_deg: float
    roll_deg: float
    ok: bool
    reason: str
    road_ran: bool
    fused_scale: float
    fused_low: float
    fused_high: float
    result: object

    def metric_depth_at_input(self) -> np.ndarray | None:
        """(H, W) float32 metres at the input image's resolution (NaN outside the network's window)."""
        return self.result.metric_depth_at_input()  # type: ignore[attr-defined]


class MetricDepthStream:
    """Metric depth frame by frame for one camera.

    Args:
        camera: the ``Camera`` of the frames (size, K, height, mounting, distortion).
        depth_model: a ``networks.DepthModel``, a checkpoint folder or release name (as
            ``--depth-model``), or None for the shipped network.
        road_source: a road source (``road_sources``) or a ``--road-source`` spec ("ground", or
            ``KIND:PATH``).
        road_every: run the road source on every Nth frame (1: every frame).
        framing, calibration: as ``MetricDepthPipeline``'s ("auto" each: as ``predict``'s).
        interval_floor: the intervals' floor (None: the network's measured one, ``calibration.floors``).
    """

    def __init__(
        self,
        camera: Camera,
        depth_model=None,
        road_source="ground",
        *,
        road_every: int = 1,
        framing: str = "auto",
        calibration: str = "auto",
        interval_floor: float | None = None,
    ):
        if not isinstance(camera, Camera):
            raise InputError(f"camera must be a roadscale.Camera, got {type(camera).__name__}")
        self.road_every = int(check_number("road_every", road_every, 1, 10_000, integer=True))
        model, folder = _depth_model(depth_model)
        kind = resolve_calibration(calibration, model.width)
        floor, jitter, _ = resolve_interval(folder, interval_floor, kind)
        road = road_source_from_spec(road_source) if isinstance(road_source, str) else road_source
        self.pipeline = Stack.of(model, road, framing, floor, str(kind)).pipeline_for(camera)
        self.tracker = ScaleTracker(jitter=jitter)
        self._held: np.ndarray | None = None
        self._since = 0
        self._index = 0

    def reset(self) -> None:
        """Forget the held road mask and the sequence scale (a new drive, a cut in the video)."""
        self._held, self._since = None, 0
        self.tracker.reset()

    def __call__(self, rgb: np.ndarray, timestamp: float | None = None) -> StreamFrame:
        """One (H, W, 3) uint8 RGB frame of the camera's size -> its ``StreamFrame``."""
        pipeline = self.pipeline
        window = pipeline.prepare(np.asarray(rgb))
        run_road = self._held is None or self._since % self.road_every == 0
        if run_road:
            batch = pipeline.prepare_windows([window])
            self._since = 0
        else:
            batch = pipeline.prepare_windows([window], road_masks=[self._held])
        result = pipeline.run_prepared(batch)[0]
        cal = result.calibration
        if run_road:
            self._held = result.road_mask
        self._since += 1
        if not run_road and not cal.ok:
            self._since = 0  # the held road failed: the next frame looks again
        fused = self.tracker.update(cal.scale if cal.ok else math.nan, cal.scale_low, cal.scale_high)
        frame = StreamFrame(
            self._index,
            timestamp,
            result.metric_depth,
            cal.scale,
            cal.scale_low,
            cal.scale_high,
            cal.pitch_deg,
            cal.roll_deg,
            cal.ok,
            str(cal.reason),
            run_road,
            fused.scale,
            fused.scale_low,
            fused.scale_high,
            result,
        )
        self._index += 1
        return frame


def _depth_model(depth_model):
    """(DepthModel, its checkpoint folder or None) of ``depth_model``: a folder, a release's name or
    "shipped" (``networks.downloads.resolve_depth_model``, as ``--depth-model``), or a model."""
    if depth_model is None or isinstance(depth_model, str | os.PathLike):
        from .networks import load_depth_model
        from .networks.downloads import SHIPPED, resolve_depth_model

        folder = resolve_depth_model(str(depth_model or SHIPPED), "depth_model")
        return load_depth_model(folder), folder
    return depth_model, None
