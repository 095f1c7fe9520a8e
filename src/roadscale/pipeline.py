"""Image -> (undistort) -> framing -> depth network -> road source -> calibration -> metric depth.

``MetricDepthPipeline`` ties the stages together for one ``Camera``; each is
replaceable: any ``DepthModel``, any road source (``roadscale.road_sources``: one
``road_mask(frame)`` call whatever the source), any calibrator with
``calibrate(depth, road_mask, K)``. The framing (``roadscale.camera.Framing``) decides
which window of the image the network sees; the results come on the network's grid
and, through the disparity, at the input image's own resolution.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .calibration import Calibration, CalibrationKind, Reason, RoadCalibrator
from .calibration.floors import DEFAULT_FLOOR
from .calibration.result import resolve_calibration
from .camera import Camera, FramedView, Framing, Undistorter
from .errors import InputError
from .geometry.disparity import disp_to_depth
from .road_sources import ImageRoadSource, RoadFrame, as_road_source

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

if TYPE_CHECKING:
    import torch

__all__ = [
    "MetricDepthPipeline", "FrameResult", "PreparedBatch", "StageTimer", "BLANK_IMAGE_IQR", "road_schedule",
    "NOISE_CORRELATION", "is_blank",
]  # fmt: skip

#: Interquartile range of the luminance (8-bit levels) under which the network's input is blank:
#: a covered lens, a dead sensor, a black or white frame. The depth network still predicts its
#: prior there (a road-like ramp), which a segmentation-free ground detector would take for a
#: road. The quartiles, not the standard deviation: a dashcam's burnt-in date and speed must not
#: make a black frame look like a scene (real frames at 4% of their brightness keep 2.7-4.7).
BLANK_IMAGE_IQR = 2.0
#: Neighbouring pixels' luminance correlation (the smaller of across and down) under which the
#: network's input is noise, not a scene: a covered lens at night with the gain turned up, a dead
#: sensor's noise. Measured on the network's input (Lanczos to 64x192 and 192x640): the 56 real
#: KITTI frames in ../shared 0.836 and up (median 0.89 at 64x192), the same at 4-10% brightness
#: with sensor noise 0.827 and up, uniform and Gaussian noise of several sizes 0.10-0.18.
NOISE_CORRELATION = 0.5


def is_blank(image: np.ndarray, valid: np.ndarray | None = None) -> bool:
    """Whether an (h, w, 3) uint8 image (its ``valid`` pixels) has no content to predict depth from:
    nearly uniform (``BLANK_IMAGE_IQR``) or noise with no spatial structure (``NOISE_CORRELATION``)."""
    luminance = image.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    values = luminance[valid] if valid is not None else luminance.ravel()
    if values.size == 0:
        return True
    q1, q3 = np.percentile(values, [25, 75])
    if float(q3 - q1) < BLANK_IMAGE_IQR:
        return True
    return _neighbour_correlation(luminance, valid) < NOISE_CORRELATION


def _neighbour_correlation(luminance: np.ndarray, valid: np.ndarray | None) -> float:
    """The smaller of the correlations of horizontally and of vertically adjacent pixels (both valid)."""
    ok = np.ones(luminance.shape, dtype=bool) if valid is None else valid
    correlations = []
    for a, b, both in (
        (luminance[:, :-1], luminance[:, 1:], ok[:, :-1] & ok[:, 1:]),
        (luminance[:-1], luminance[1:], ok[:-1] & ok[1:]),
    ):
        x, y = a[both].astype(np.float64), b[both].astype(np.float64)
        if x.size < 2:
            continue
        x, y = x - x.mean(), y - y.mean()
        norm = float(np.sqrt((x * x).sum() * (y * y).sum()))
        correlations.append(float((x * y).sum()) / norm if norm > 0 else 1.0)
    return min(correlations, default=1.0)


class StageTimer:
    """Wall seconds per stage (``with timer("network"): ...``), summed; a no-op when not enabled."""

    def __init__(self, enabled: bool = False):
        self.enabled = enabled
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        if not self.enabled:
            yield
            return
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


@dataclass
class PreparedBatch:
    """Images ready for the network: the image parts of the framed windows (input resolution, no
    padding) and the (B, 3, h, w) tensor; ``road_frames``: which frames run the road source (the
    others take the latest mask before them in the batch; None: every frame)."""

    windows: list
    tensor: torch.Tensor
    road_masks: list | None = None
    road_frames: list[bool] | None = None


def road_schedule(sequences: list[str], every: int) -> list[bool]:
    """Which frames of a batch run the road source under ``--road-every``: the first of each run of
    one sequence's frames, and every ``every``-th after it (the schedule of a batch depends on that
    batch alone, so a resumed run recomputes a batch exactly as an uninterrupted one did)."""
    flags, previous, since = [], None, 0
    for sequence in sequences:
        since = 0 if sequence != previous else since + 1
        flags.append(since % every == 0)
        previous = sequence
    return flags


def _scheduled(flags: list[bool] | None, count: int, compute, held=None) -> list:
    """``compute(i)`` for each scheduled frame i, the latest result before it for the others
    (``held``: the one before the batch, where a schedule runs across batches; else computed)."""
    out: list = []
    for i in range(count):
        previous = out[-1] if out else held
        out.append(compute(i) if flags is None or flags[i] or previous is None else previous)
    return out


@dataclass
class FrameResult:
    """One frame through the pipeline (arrays on the depth network's (h, w) grid).

    Attributes:
        disparity: (h, w) sigmoid disparity of the network.
        relative_depth: (h, w) depth in the network's unknown unit.
        road_mask: (h, w) bool road pixels used (never on padding).
        K: (3, 3) intrinsics of the (h, w) grid.
        calibration: scale, plane, pitch, roll, ok, reason.
        metric_depth: (h, w) metres, or None when the frame got no scale.
        view: the framing (window in the input image, the grid's camera).
        image: (h, w, 3) uint8 the network's input, resized (colours of the grid's pixels).
    """

    disparity: np.ndarray
    relative_depth: np.ndarray
    road_mask: np.ndarray
    K: np.ndarray
    calibration: Calibration
    metric_depth: np.ndarray | None
    view: FramedView | None = None
    image: np.ndarray | None = None

    def metric_depth_at_input(self) -> np.ndarray | None:
        """(H, W) float32 metres at the input image's resolution (NaN outside the network's window,
        the disparity resized as Monodepth2's evaluation does), or None without a scale."""
        if not self.calibration.ok or self.view is None:
            return None
        scaled_disparity = disp_to_depth(self.disparity.astype(np.float64))[0]
        full = self.view.to_image(scaled_disparity.astype(np.float32))
        return self.calibration.metric_depth_of_inverse(full).astype(np.float32)


class MetricDepthPipeline:
    """Metric depth for images of one camera.

    Args:
        depth_model: a ``roadscale.networks.DepthModel``.
        road_source: a ``roadscale.road_sources.RoadSource`` (or a segmenter / ``GroundDetector``,
            wrapped by ``as_road_source``).
        camera: the ``roadscale.Camera`` of the input images (its size, K, height, mounting,
            distortion).
        framing: "auto" (default: "focal" for a network 320 or more pixels wide, else "crop"),
            "crop", "squash", "pad" or "focal", or a ``Framing``.
        calibrator: defaults to ``RoadCalibrator`` with the camera's height and mounting.
        interval_floor: the default calibrator's interval floor (``calibration.floors``: the depth
            network's measured one, ``interval_floor_for``).
        calibration: the default calibrator's ``CalibrationKind`` (scale, or scale + shift with the
            camera's mounting as the horizon), or "auto" (the default, as ``predict``'s:
            ``calibration.resolve_calibration``).
    """

    def __init__(
        self,
        depth_model,
        road_source,
        camera: Camera,
        framing="auto",
        calibrator=None,
        interval_floor: float = DEFAULT_FLOOR,
        calibration: CalibrationKind | str = "auto",
    ):
        if not isinstance(camera, Camera):
            raise InputError(f"camera must be a roadscale.Camera, got {type(camera).__name__}")
        self.depth_model = depth_model
        self.road_source = as_road_source(road_source)
        self.camera = camera
        self.undistort = Undistorter(camera) if camera.is_distorted else None
        grid = (depth_model.height, depth_model.width)
        self.framing = framing if isinstance(framing, Framing) else Framing(grid, framing)
        if self.framing.grid != grid:
            raise InputError(f"the framing is for a {self.framing.grid} network, the model's is {grid}")
        self.view = self.framing.view(camera.undistorted())
        self.K = self.view.K
        self._valid = self.view.valid_grid()
        self.timer = StageTimer()
        # The last road masks made, for a --road-every schedule that runs across batches: the image
        # road source's (made where batches are prepared) and the depth-based one's (where they run).
        self._held_image_mask: np.ndarray | None = None
        self._held_depth_mask: np.ndarray | None = None
        self.calibrator = calibrator or RoadCalibrator(
            camera_height=camera.camera_height,
            expected_pitch_deg=camera.pitch_deg,
            expected_roll_deg=camera.roll_deg,
            interval_floor=interval_floor,
            kind=resolve_calibration(calibration, depth_model.width),
        )

    @property
    def image_size(self) -> tuple[int, int]:
        return self.camera.size

    def undistorted(self, image: np.ndarray) -> np.ndarray:
        """An (H, W, 3) uint8 image of the camera's size with its lens distortion undone."""
        if image.shape[:2] != self.camera.size:
            raise InputError(
                f"image is {image.shape[1]}x{image.shape[0]}, the pipeline's camera "
                f"({self.camera.name}) is {self.camera.width}x{self.camera.height}"
            )
        return self.undistort(image) if self.undistort is not None else image

    def prepare(self, image: np.ndarray) -> np.ndarray:
        """The network's view of an (H, W, 3) uint8 image: undistorted, framed (not yet resized)."""
        return self.view.window(self.undistorted(image))

    def run(self, images: list[np.ndarray]) -> list[FrameResult]:
        """Process a batch of (H, W, 3) uint8 images of the camera's size (one network call)."""
        return self.run_prepared(self.prepare_batch(images))

    def prepare_batch(self, images: list[np.ndarray], road_frames: list[bool] | None = None) -> PreparedBatch:
        """The CPU work before the network (undistort, frame, resize once): a reader thread may do it.
        ``road_frames``: which frames run the road source (``road_schedule``; None: all)."""
        return self.prepare_windows([self.prepare(image) for image in images], road_frames)

    def prepare_windows(
        self, windows: list[np.ndarray], road_frames: list[bool] | None = None, road_masks: list | None = None
    ) -> PreparedBatch:
        """``prepare_batch`` of windows already framed (``prepare``'s outputs). ``road_masks``: (h, w)
        bool grid masks to use instead of the road source (a held road: ``stream.MetricDepthStream``)."""
        from .networks.models import images_to_tensor

        grid = self.view.grid  # the network's own, or a grid of the camera's (``fit``)
        # Only the image part is resized (a narrow lens's focal window is mostly padding: resizing
        # its black too cost 300 ms a 2464x2056 frame).
        batch = PreparedBatch(
            windows,
            images_to_tensor(np.stack([self.view.to_grid(w) for w in windows]), grid),
            road_frames=road_frames,
        )
        if road_masks is not None:
            batch.road_masks = list(road_masks)
        elif isinstance(self.road_source, ImageRoadSource):
            # A road source that looks at the image alone runs here, beside the depth network of
            # the previous batch when a reader thread prepares batches (runs.predict). It sees the
            # image part only: padding would take its input pixels from the road.
            r0, r1, c0, c1 = self.view.grid_part
            source = self.road_source

            def mask_of(i: int) -> np.ndarray:
                return self.view.mask_to_grid(source.image_mask(windows[i], (r1 - r0, c1 - c0)))

            with self.timer("road"):
                batch.road_masks = _scheduled(road_frames, len(windows), mask_of, self._held_image_mask)
            self._held_image_mask = batch.road_masks[-1] if batch.road_masks else None
        return batch

    def run_prepared(self, batch: PreparedBatch) -> list[FrameResult]:
        """The network, the road source and the calibration of a prepared batch."""
        windows, tensor = batch.windows, batch.tensor
        grid = self.view.grid
        timer = self.timer
        with timer("network"):
            disparities = self.depth_model.predict_disparity(tensor)
        network_images = (tensor.permute(0, 2, 3, 1).numpy() * 255.0 + 0.5).astype(np.uint8)
        results = []
        masks = batch.road_masks or [None] * len(windows)
        # The depth-based road source's latest mask (--road-every): a batch whose first frame is not
        # scheduled (a live run's schedule goes on across batches) starts from the last batch's.
        latest = self._held_depth_mask
        for i, (window, disparity, small, ready) in enumerate(
            zip(windows, disparities, network_images, masks, strict=True)
        ):
            depth = disp_to_depth(disparity.astype(np.float64))[1]
            mask = ready
            if batch.road_masks is None:
                if batch.road_frames is None or batch.road_frames[i] or latest is None:
                    with timer("road"):
                        frame = RoadFrame(depth=depth, K=self.K, image=window, camera=self.view.camera)
                        latest = self.road_source.road_mask(frame)
                        latest = np.zeros(grid, dtype=bool) if latest is None else latest
                mask = latest
            mask = (np.zeros(grid, dtype=bool) if mask is None else mask) & self._valid
            with timer("calibrate"):
                if is_blank(small, self._valid):
                    cal = Calibration.failed(getattr(self.calibrator, "name", "road"), Reason.BLANK_IMAGE)
                else:
                    cal = self.calibrator.calibrate(depth, mask, self.K)
            metric = cal.metric_depth(depth) if cal.ok else None
            if metric is not None and not self._valid.all():
                metric = np.where(self._valid, metric, np.nan)
            results.append(FrameResult(disparity, depth, mask, self.K, cal, metric, self.view, small))
        self._held_depth_mask = latest
        return results
