"""A user's drives as training samples: the frames ``predict`` would show the network, sampled.

Training targets are spread over each drive (at most ``max_samples`` in all), each with its two
neighbours in the frame stream; a target whose neighbours look alike (the car standing still)
teaches the photometric loss nothing and is left out. Every frame is stored as the network sees
it in ``predict``: framed for this camera and resized onto the network's grid, so that training
and prediction see the same pixels at the same focal length. The layout is KITTI raw's (one date
folder with the grid's calibration, one drive folder per input, a split file), which the training
recipe (``training.MonoDataset``) reads as it is; each target also gets its road mask inside the
flat-road window (``road_02/``) and its road scale, for the road term.
"""

from __future__ import annotations

import io
import math
import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from ..camera import Camera, write_camera_file
from ..camera.files import DRIVE_CAMERA_FILE
from ..errors import InputError
from ..geometry.road_prior import flat_road_window
from ..io import write_bytes
from ..kitti import SplitEntry
from ..kitti.calib import raw_calibration_text, write_raw_calibration
from ..kitti.split import write_split_file
from ..runs.inputs import FrameItem

if TYPE_CHECKING:
    from ..pipeline import MetricDepthPipeline

__all__ = [
    "MIN_MOTION",
    "TRAINING_RATE",
    "TrainingFrames",
    "prepare_frames",
    "DATE",
    "frame_step",
    "still_difference",
]

#: The date folder of the prepared drives (one camera: one calibration).
DATE = "2000_01_01"
#: A target is kept when its two neighbours differ by at least this much: the mean absolute
#: difference of their grey grid images at a quarter of the grid's size, in [0, 1]. Measured on the
#: real KITTI frames in ../shared at 640x192 (focal framing): 0.0014-0.0017 between a frame and its
#: JPEG copy (a camera standing still sees no more than its noise), 0.031-0.066 on drive 0060 (the
#: car creeping in a traffic jam), 0.14-0.20 on drive 0023 (0.9 m a frame).
MIN_MOTION = 0.02
#: Frames a second the recipe's neighbours are apart by default (KITTI's rate: about a metre a
#: frame at town speeds); ``frame_step`` picks a video's ``--every`` from it.
TRAINING_RATE = 10.0


def frame_step(fps: float | None) -> int:
    """Every how many frames of a video at ``fps`` to keep, so that kept frames come at about
    ``TRAINING_RATE`` a second (1 when the rate is unknown or lower)."""
    return max(1, round(fps / TRAINING_RATE)) if fps else 1


def still_difference(a: np.ndarray, b: np.ndarray) -> float:
    """How different two (h, w, 3) uint8 frames look: the mean absolute difference of their grey
    images at a quarter of the size, in [0, 1] (compression noise and small shakes average out)."""

    def grey(image: np.ndarray) -> np.ndarray:
        h, w = (image.shape[0] // 4) * 4, (image.shape[1] // 4) * 4
        g = image[:h, :w].astype(np.float32).mean(axis=2) / 255.0
        return g.reshape(h // 4, 4, w // 4, 4).mean(axis=(1, 3))

    return float(np.mean(np.abs(grey(a) - grey(b))))


@dataclass
class TrainingFrames:
    """What ``prepare_frames`` wrote.

    Attributes:
        root: the KITTI-raw-layout folder (``DATE/`` with the grid's calibration, a drive a group).
        split: the split file of the training targets.
        samples: training targets (each with both neighbours).
        still: targets left out because the car did not move.
        frames: frames read from the inputs.
        scales: each kept target's road scale (metres per network unit; NaN where none).
        drives: drive folder -> the input it came from.
        camera: the camera of the network's grid (K, size, height, mounting), as stored.
    """

    root: Path
    split: Path
    samples: int
    still: int
    frames: int
    scales: list[float] = field(default_factory=list)
    drives: dict[str, str] = field(default_factory=dict)
    camera: Camera | None = None

    @property
    def road_offset(self) -> float:
        """The road plane's distance below the camera in network units: the camera height over
        the median road scale of the targets (NaN when none had one)."""
        finite = [s for s in self.scales if math.isfinite(s)]
        if not finite or self.camera is None:
            return math.nan
        return self.camera.camera_height / float(np.median(finite))

    @property
    def scale_spread(self) -> float:
        """The targets' road scales' interquartile range over their median (NaN with fewer than 4)."""
        finite = [s for s in self.scales if math.isfinite(s)]
        if len(finite) < 4:
            return math.nan
        q1, median, q3 = np.percentile(finite, [25, 50, 75])
        return float((q3 - q1) / median)

    def as_dict(self) -> dict:
        return {
            "samples": self.samples,
            "still": self.still,
            "frames": self.frames,
            "drives": self.drives,
            "road_offset": self.road_offset,
            "scale_spread": self.scale_spread,
            "scales": self.scales,
        }


def _jpeg(image: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    # Monodepth2's own KITTI training copies are JPEG at this quality: a tenth of the PNG's size.
    Image.fromarray(image).save(buffer, format="JPEG", quality=95)
    return buffer.getvalue()


def _png(mask: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(mask.astype(np.uint8) * 255).save(buffer, format="PNG")
    return buffer.getvalue()


class _Drive:
    """One input's frames as they stream by: its folder, its last three frames, what is written."""

    def __init__(self, root: Path, index: int, source: str):
        self.folder = f"{DATE}/{DATE}_drive_{index:04d}_sync"
        self.path = root / self.folder
        self.source = source
        self.recent: list[tuple[int, FrameItem]] = []  # (position in the drive, frame), the last three
        self.count = 0
        self.written: set[int] = set()


def prepare_frames(
    items: Iterable[FrameItem],
    pipeline_for: Callable[[Camera], MetricDepthPipeline],
    out: Path,
    stride: int = 1,
    max_samples: int = 1000,
    min_motion: float = MIN_MOTION,
    progress: Callable[[int], None] | None = None,
) -> TrainingFrames:
    """Sample training targets from the frames and write them as ``TrainingFrames`` into ``out``.

    Args:
        items: the frames of one camera's drives, in order (``runs.inputs.iter_frames``); a group
            is a drive.
        pipeline_for: ``pipeline_for(camera)`` -> its ``MetricDepthPipeline`` (the framing, the
            road source and a scale-only calibrator: the road mask and scale of each target).
        out: the folder to write (created; it must not exist).
        stride: every ``stride``-th frame position of a drive, from the second, is a target (with
            its neighbours).
        max_samples: stop after this many targets.
        min_motion: a target is kept when its neighbours differ by this much (``still_difference``).
        progress: called with 1 for every frame read.

    Raises:
        InputError: a drive shorter than three frames, or no target with motion.
    """
    if out.exists():
        raise InputError(f"{out}: already exists")
    out.mkdir(parents=True)
    result = TrainingFrames(out, out / "train_files.txt", 0, 0, 0)
    entries: list[SplitEntry] = []
    drives: dict[str, _Drive] = {}
    pipeline: MetricDepthPipeline | None = None
    for item in items:
        result.frames += 1
        if progress is not None:
            progress(1)
        if pipeline is None:
            pipeline = pipeline_for(item.camera)
            _write_camera(out, pipeline)
            result.camera = pipeline.view.camera
        elif item.camera != pipeline.camera:
            raise InputError(f"{item.path}: another camera than the first input's: adapt learns one camera")
        drive = drives.get(item.group)
        if drive is None:
            drive = drives[item.group] = _Drive(out, len(drives), str(item.path))
            note = "the network's grid, as adapt stores it"
            write_camera_file(drive.path / DRIVE_CAMERA_FILE, pipeline.view.camera, note)
        position = drive.count
        drive.count += 1
        drive.recent = [*drive.recent[-2:], (position, item)]
        target = position - 1
        if len(drive.recent) == 3 and (target - 1) % stride == 0 and result.samples < max_samples:
            if _add_target(drive, pipeline, min_motion, result):
                entries.append(SplitEntry(drive.folder, target, "l"))
    short = [d.source for d in drives.values() if d.count < 3]
    if not drives or short:
        raise InputError(
            f"{short[0] if short else 'the input'}: shorter than three frames: no training triplet"
        )
    if not entries:
        raise InputError(
            f"no frame of the drive moves against its neighbours ({result.still} targets looked still, "
            f"below {min_motion} mean difference): the car stood still? Give a drive where it moves"
        )
    result.drives = {d.folder: d.source for d in drives.values()}
    write_split_file(result.split, entries)
    return result


def _add_target(drive: _Drive, pipeline, min_motion: float, result: TrainingFrames) -> bool:
    """Frame the last three frames, keep the middle one as a target if they move; write them."""
    (_, before), (position, item), (_, after) = drive.recent
    grids = {}
    for offset, frame in ((-1, before), (1, after)):
        grids[offset] = pipeline.view.to_grid(pipeline.prepare(frame.load()))
    if still_difference(grids[-1], grids[1]) < min_motion:
        result.still += 1
        return False
    [frame_result] = pipeline.run([item.load()])
    grids[0] = frame_result.image
    images = drive.path / "image_02" / "data"
    for offset, grid in grids.items():
        if position + offset not in drive.written:
            write_bytes(images / f"{position + offset:010d}.jpg", _jpeg(grid), durable=False)
            drive.written.add(position + offset)
    road = frame_result.road_mask & _window(pipeline)
    if road.any():  # the road term skips a mask of too few pixels (training.losses.MIN_ROAD_PIXELS)
        write_bytes(drive.path / "road_02" / "data" / f"{position:010d}.png", _png(road), durable=False)
    calibration = frame_result.calibration
    result.scales.append(float(calibration.scale) if calibration.ok else math.nan)
    result.samples += 1
    return True


def _window(pipeline) -> np.ndarray:
    camera = pipeline.view.camera
    return flat_road_window(
        pipeline.K, camera.size, camera.camera_height, pitch_deg=camera.pitch_deg, roll_deg=camera.roll_deg
    )


def _write_camera(out: Path, pipeline) -> None:
    camera = pipeline.view.camera
    write_raw_calibration(out / DATE, raw_calibration_text(pipeline.K, camera.size, "roadscale adapt"))


def remove_partial(out: Path) -> None:
    """Remove a ``prepare_frames`` folder that did not finish (only ever one this module wrote)."""
    if out.is_dir():
        shutil.rmtree(out)
