"""Image -> (undistort) -> framing -> depth network -> road source -> calibration -> metric depth.

``MetricDepthPipeline`` ties the stages together for one ``Camera``; each is
replaceable: any ``DepthModel``, any road source (``roadscale.road_sources``: one
``road_mask(frame)`` call whatever the source), any calibrator with
``calibrate(depth, road_mask, K)``. The framing (``roadscale.camera.Framing``) decides
which window of the image the network sees; the results come on the network's grid
and, through the disparity, at the input image's own resolution.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .calibration import Calibration, CalibrationKind, Reason, RoadCalibrator
from .calibration.floors import DEFAULT_FLOOR, widened
from .calibration.result import resolve_calibration
from .camera import Camera, FramedView, Framing, Undistorter
from .camera.domain import domain_gap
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
    if valid is not None and valid.all():
        valid = None  # every pixel: no masked copies (this runs on every frame of a run)
    values = luminance[valid] if valid is not None else luminance.ravel()
    if values.size == 0:
        return True
    q1, q3 = np.percentile(values, [25, 75])
    if float(q3 - q1) < BLANK_IMAGE_IQR:
        return True
    return _neighbour_correlation(luminance, valid) < NOISE_CORRELATION


def _neighbour_correlation(luminance: np.ndarray, valid: np.ndarray | None) -> float:
    """The smaller of the correlations of horizontally and of vertically adjacent pixels (both valid)."""
    correlations = []
    for a, b, both in (
        (luminance[:, :-1], luminance[:, 1:], None if valid is None else valid[:, :-1] & valid[:, 1:]),
        (luminance[:-1], luminance[1:], None if valid is None else valid[:-1] & valid[1:]),
    ):
        if both is None:
            x, y = a.astype(np.float64).ravel(), b.astype(np.float64).ravel()
        else:
            x, y = a[both].astype(np.float64), b[both].astype(np.float64)
        if x.size < 2:
            continue
        x -= x.mean()
        y -= y.mean()
        norm = float(np.sqrt((x @ x) * (y @ y)))
        correlations.append(float(x @ y) / norm if norm > 0 else 1.0)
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
    #: (B, h, w, 3) uint8: the tensor's images as they were before the float conversion (None: taken
    #: back from the tensor, which gives the same bytes).
    grid_images: np.ndarray | None = None
    road_frames: list[bool] | None = None
    #: Which frames the image road source ran on (the others hold the mask before them).
    road_ran: list[bool] | None = None
    #: ``--road-every auto``: a frame on a held mask that calibrates badly finds its road again.
    refind: bool = False


@dataclass
class _HeldRoad:
    """What a batch's frames hold between road runs (--road-every): the depth-based source's latest
    mask, a road the image source found again, and the inlier ratio a held road is judged by."""

    depth_mask: np.ndarray | None = None
    found_image_mask: np.ndarray | None = None
    reference: float | None = None
    #: The grey network image (h, w) of the frame where the road last ran, in [0, 1].
    reference_grey: np.ndarray | None = None


#: ``--road-every auto``: a frame on a held road mask has its own road found (a lane change, a car
#: cutting in, a cut in the video: the held mask no longer lies on this frame's road) when its
#: calibration fails, keeps under STALE_INLIER_SHARE of the inlier ratio of the frame where the road
#: last ran, or its grey image under the held mask differs from that frame's by more than
#: STALE_IMAGE_CHANGE on average (0-1 grey levels). Measured on real KITTI frames: 0.03-0.07 three
#: frames apart on drive 0060 (the car creeping in traffic), 0.20-0.28 on drive 0023 (driving at
#: speed: the road found again there too), 0.29-0.30 across a cut from 0060 to 0023, where the held
#: mask moved the scale by 1.1% and 4.3% and kept its inlier ratio (0.82 against 0.75).
STALE_INLIER_SHARE = 0.85
STALE_IMAGE_CHANGE = 0.15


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


def _scheduled(flags: list[bool] | None, count: int, compute, held=None) -> tuple[list, list[bool]]:
    """``compute(i)`` for each scheduled frame i, the latest result before it for the others
    (``held``: the one before the batch, where a schedule runs across batches; else computed);
    and which frames were computed."""
    out: list = []
    ran: list[bool] = []
    for i in range(count):
        previous = out[-1] if out else held
        ran.append(flags is None or flags[i] or previous is None)
        out.append(compute(i) if ran[-1] else previous)
    return out, ran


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
        interval_floor: the default calibrator's interval floor on the training camera's field of
            view (``calibration.floors``: the depth network's measured one, ``interval_floor_for``),
            widened for a camera far from the training camera or filling less of the grid
            (``DomainGap.interval_widening``).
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
        undistorted = camera.undistorted()
        self.view = self.framing.view(undistorted)
        # How far the camera, as shown, is from the training camera (height, horizon, roll, focal,
        # the share of the grid it fills): the network's road scale there is off by a bias the road
        # cannot show, so its interval floor widens (``DomainGap.interval_widening``); the run's
        # manifest and warning read it too.
        self.domain_gap = domain_gap(undistorted, self.view)
        self.K = self.view.K
        self._valid = self.view.valid_grid()
        self.timer = StageTimer()
        # The last road masks made, for a --road-every schedule that runs across batches: the image
        # road source's (made where batches are prepared) and the depth-based one's (where they run).
        self._held_image_mask: np.ndarray | None = None
        self._held_depth_mask: np.ndarray | None = None
        # The inlier ratio and grey image a held road is judged by (--road-every auto).
        self._reference: tuple[float | None, np.ndarray | None] = (None, None)
        self._road_lock = threading.Lock()
        #: Frames whose held road calibrated badly and had their road found again (--road-every auto).
        self.roads_found_again = 0
        self.calibrator = calibrator or RoadCalibrator(
            camera_height=camera.camera_height,
            expected_pitch_deg=camera.pitch_deg,
            expected_roll_deg=camera.roll_deg,
            interval_floor=widened(interval_floor, self.domain_gap.interval_widening),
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

    def prepare_batch(
        self, images: list[np.ndarray], road_frames: list[bool] | None = None, refind: bool = False
    ) -> PreparedBatch:
        """The CPU work before the network (undistort, frame, resize once): a reader thread may do it.
        ``road_frames``: which frames run the road source (``road_schedule``; None: all); ``refind``:
        a frame on a held mask that calibrates badly finds its road again (``--road-every auto``)."""
        batch = self.prepare_windows([self.prepare(image) for image in images], road_frames)
        batch.refind = refind
        return batch

    def prepare_windows(
        self, windows: list[np.ndarray], road_frames: list[bool] | None = None, road_masks: list | None = None
    ) -> PreparedBatch:
        """``prepare_batch`` of windows already framed (``prepare``'s outputs). ``road_masks``: (h, w)
        bool grid masks to use instead of the road source (a held road: ``stream.MetricDepthStream``)."""
        from .networks.models import images_to_tensor

        grid = self.view.grid  # the network's own, or a grid of the camera's (``fit``)
        # Only the image part is resized (a narrow lens's focal window is mostly padding: resizing
        # its black too cost 300 ms a 2464x2056 frame).
        grid_images = np.stack([self.view.to_grid(w) for w in windows])
        batch = PreparedBatch(
            windows, images_to_tensor(grid_images, grid), road_frames=road_frames, grid_images=grid_images
        )
        if road_masks is not None:
            batch.road_masks = list(road_masks)
        elif isinstance(self.road_source, ImageRoadSource):
            # A road source that looks at the image alone runs here, beside the depth network of
            # the previous batch when a reader thread prepares batches (runs.predict).
            with self.timer("road"):
                batch.road_masks, batch.road_ran = _scheduled(
                    road_frames, len(windows), lambda i: self._image_mask(windows[i]), self._held_image_mask
                )
            self._held_image_mask = batch.road_masks[-1] if batch.road_masks else None
        return batch

    def _image_mask(self, window: np.ndarray) -> np.ndarray:
        """The image road source's (h, w) grid mask of a framed window. It sees the image part only
        (padding would take its input pixels from the road); one call at a time, as the reader's
        batches and a road found again where batches run may overlap."""
        r0, r1, c0, c1 = self.view.grid_part
        source = self.road_source
        assert isinstance(source, ImageRoadSource)
        with self._road_lock:
            mask = source.image_mask(window, (r1 - r0, c1 - c0))
        return self.view.mask_to_grid(mask)

    def _depth_mask(self, depth: np.ndarray, window: np.ndarray) -> np.ndarray:
        """The road source's (h, w) grid mask from the network's depth (all zeros where it finds none)."""
        frame = RoadFrame(depth=depth, K=self.K, image=window, camera=self.view.camera)
        mask = self.road_source.road_mask(frame)
        return np.zeros(self.view.grid, dtype=bool) if mask is None else mask

    def _calibrate(self, small: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> Calibration:
        with self.timer("calibrate"):
            if is_blank(small, self._valid):
                return Calibration.failed(getattr(self.calibrator, "name", "road"), Reason.BLANK_IMAGE)
            return self.calibrator.calibrate(depth, mask, self.K)

    @staticmethod
    def _is_stale(cal: Calibration, hold: _HeldRoad, grey: np.ndarray, mask: np.ndarray) -> bool:
        """A held road that no longer fits this frame (STALE_INLIER_SHARE, STALE_IMAGE_CHANGE)."""
        if not cal.ok or (
            hold.reference is not None and cal.inlier_ratio < STALE_INLIER_SHARE * hold.reference
        ):
            return True
        if hold.reference_grey is None or not mask.any():
            return False
        return float(np.abs(grey[mask] - hold.reference_grey[mask]).mean()) > STALE_IMAGE_CHANGE

    def run_prepared(self, batch: PreparedBatch) -> list[FrameResult]:
        """The network, the road source and the calibration of a prepared batch."""
        windows, tensor = batch.windows, batch.tensor
        with self.timer("network"):
            disparities = self.depth_model.predict_disparity(tensor)
        network_images = batch.grid_images
        if network_images is None:
            network_images = (tensor.permute(0, 2, 3, 1).numpy() * 255.0 + 0.5).astype(np.uint8)
        results = []
        hold = self._hold_for(batch)
        for i, (window, disparity, small) in enumerate(
            zip(windows, disparities, network_images, strict=True)
        ):
            depth = disp_to_depth(disparity.astype(np.float64))[1]
            mask, ran = self._road_of(batch, i, window, depth, hold)
            cal = self._calibrate(small, depth, mask)
            grey = small.mean(axis=2) / 255.0 if batch.refind else None
            if grey is not None and not ran and self._is_stale(cal, hold, grey, mask):
                mask, cal = self._find_again(batch, window, depth, small, hold)
                ran = True
            if ran:
                hold.reference = cal.inlier_ratio if cal.ok else None
                hold.reference_grey = grey
            metric = cal.metric_depth(depth) if cal.ok else None
            if metric is not None and not self._valid.all():
                metric = np.where(self._valid, metric, np.nan)
            results.append(FrameResult(disparity, depth, mask, self.K, cal, metric, self.view, small))
        self._held_depth_mask, self._reference = hold.depth_mask, (hold.reference, hold.reference_grey)
        return results

    def _hold_for(self, batch: PreparedBatch) -> _HeldRoad:
        """What the batch starts holding: the last batch's depth-based mask (a batch whose first
        frame is not scheduled: a live run's schedule goes on across batches) and, unless its first
        frame runs the road, the inlier ratio a held road is judged by (else a batch depends on
        itself alone, as a resumed run needs)."""
        if batch.road_masks is None:
            first_runs = batch.road_frames is None or batch.road_frames[0]
        else:
            first_runs = bool(batch.road_ran and batch.road_ran[0])
        if first_runs:
            return _HeldRoad(self._held_depth_mask)
        return _HeldRoad(self._held_depth_mask, None, *self._reference)

    def _road_of(
        self, batch: PreparedBatch, i: int, window, depth, hold: _HeldRoad
    ) -> tuple[np.ndarray, bool]:
        """Frame i's road mask on the valid grid pixels, and whether the road source ran for it."""
        if batch.road_masks is None:
            ran = batch.road_frames is None or batch.road_frames[i] or hold.depth_mask is None
            if ran:
                with self.timer("road"):
                    hold.depth_mask = self._depth_mask(depth, window)
            mask = hold.depth_mask
        else:
            ran = bool(batch.road_ran and batch.road_ran[i])
            hold.found_image_mask = None if ran else hold.found_image_mask
            mask = batch.road_masks[i] if hold.found_image_mask is None else hold.found_image_mask
        return (np.zeros(self.view.grid, dtype=bool) if mask is None else mask) & self._valid, ran

    def _find_again(self, batch: PreparedBatch, window, depth, small, hold: _HeldRoad):
        """A frame's own road where its held one went stale (--road-every auto): (mask, calibration)."""
        with self.timer("road"):
            if batch.road_masks is None:
                found = hold.depth_mask = self._depth_mask(depth, window)
            else:  # also what the batches prepared from now on hold (a live run's)
                found = hold.found_image_mask = self._held_image_mask = self._image_mask(window)
        self.roads_found_again += 1
        mask = found & self._valid
        return mask, self._calibrate(small, depth, mask)
