"""One road-source protocol: every source of road pixels answers ``road_mask(frame)`` on one ``RoadFrame``.

| source | class | looks at |
| --- | --- | --- |
| a segmentation network (``KIND:PATH[@HxW]``) | ``SegmenterRoad`` | the image |
| the segmentation-free ground detector (``ground``) | ``GroundRoad`` | the predicted depth and K |
| the LiDAR's ground points, an oracle (``lidar``) | ``LidarRoad`` | the frame's Velodyne scan |
| a folder of mask files | ``MaskFolderRoad`` | the frame's mask file |
| the synthetic world's true labels, an oracle | ``LabelRoad`` | the frame's label image |

Each returns an (h, w) bool mask on the depth's grid, or None when it has nothing for
the frame (its ``missing_reason`` says why, e.g. ``no_lidar``), and has an ``identity``
that changes when its weights or files change (evaluation caches key on it).
``road_source_from_spec`` reads the ``--road-source`` option of every verb.

Optional abilities are declared, each by a protocol of its own that a source subclasses (the
pipeline and the evaluation ask ``isinstance``, never probe for a method):

| protocol | method | what it allows | sources |
| --- | --- | --- | --- |
| ``ImageRoadSource`` | ``image_mask(image, grid)`` | runs beside the depth network | ``SegmenterRoad`` |
| ``PerFrameFiles`` | ``frame_file(index)`` | caches hash the frame's file | ``MaskFolderRoad`` |
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from .calibration.result import Reason
from .ground import GroundDetector
from .imaging import resize_mask
from .io.paths import road_spec_fingerprint
from .kitti import lidar_ground
from .nominal import NOMINAL_CAMERA_HEIGHT
from .road_spec import parse_road_spec
from .synth import read_road_mask

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

if TYPE_CHECKING:
    from .camera import Camera
    from .evaluation.inputs import MaskFolder
    from .kitti import KittiFrames

__all__ = [
    "RoadFrame",
    "RoadSource",
    "ImageRoadSource",
    "PerFrameFiles",
    "SegmenterRoad",
    "GroundRoad",
    "LidarRoad",
    "MaskFolderRoad",
    "LabelRoad",
    "as_road_source",
    "road_source_from_spec",
]


@dataclass
class RoadFrame:
    """What a road source may look at for one frame.

    Attributes:
        depth: (h, w) predicted relative depth (the grid the mask is wanted on).
        K: (3, 3) intrinsics of that grid.
        image: (H, W, 3) uint8 RGB image, or None to read it from ``frames`` when needed.
        frames: the data set the frame belongs to (KITTI layout), for file-based sources.
        index: the frame's index in ``frames``.
        camera: the grid's ``roadscale.Camera`` (height above the road, mounting), when known.
    """

    depth: np.ndarray
    K: np.ndarray
    image: np.ndarray | None = None
    frames: KittiFrames | None = field(default=None, repr=False)
    index: int | None = None
    camera: Camera | None = None

    def in_data_set(self) -> tuple[KittiFrames, int]:
        """(frames, index) of a frame of a data set: what file-based sources read from."""
        if self.frames is None or self.index is None:
            raise ValueError("this road source needs the frame's data set (frames and index)")
        return self.frames, self.index

    def rgb(self) -> np.ndarray:
        if self.image is None:
            if self.frames is None or self.index is None:
                raise ValueError("this road source needs the frame's image")
            self.image = self.frames.image(self.index)
        return self.image


@runtime_checkable
class RoadSource(Protocol):
    """Anything that gives a frame's road pixels."""

    identity: str

    @property
    def missing_reason(self) -> str:
        """The ``Reason`` of a frame it has no mask for."""
        ...

    def road_mask(self, frame: RoadFrame) -> np.ndarray | None: ...


@runtime_checkable
class ImageRoadSource(RoadSource, Protocol):
    """A road source that needs the image alone (no depth), so it can run before the depth network."""

    def image_mask(self, image: np.ndarray, grid: tuple[int, int]) -> np.ndarray: ...


@runtime_checkable
class PerFrameFiles(Protocol):
    """Anything whose answer for frame ``index`` comes from a file of its own (or None)."""

    def frame_file(self, index: int) -> Path | None: ...


class SegmenterRoad(ImageRoadSource):
    """A road segmentation network (anything with ``road_mask(image) -> (H, W) bool``) on the image."""

    missing_reason = Reason.NO_ROAD_MASK

    def __init__(self, segmenter, identity: str):
        self.segmenter = segmenter
        self.identity = identity

    def road_mask(self, frame: RoadFrame) -> np.ndarray:
        return self.image_mask(frame.rgb(), frame.depth.shape)

    def image_mask(self, image: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
        """The road of an image alone (no depth needed), on a grid of ``grid`` (h, w) pixels.

        A source with this method can run before the depth network, beside it (``pipeline``).
        """
        return resize_mask(self.segmenter.road_mask(image), grid)


class GroundRoad:
    """The segmentation-free ground detector on the predicted depth itself.

    A frame that knows its camera gets the detector with that camera's height and mounting
    pitch and roll (its flat-road prior); otherwise the detector's own.
    """

    missing_reason = Reason.NO_ROAD_MASK

    def __init__(self, detector):
        self.detector = detector
        self.identity = f"ground:{detector!r}"
        self._per_camera: dict = {}

    def road_mask(self, frame: RoadFrame) -> np.ndarray:
        detector = self.detector
        if frame.camera is not None:
            key = (frame.camera.camera_height, frame.camera.pitch_deg, frame.camera.roll_deg)
            if key not in self._per_camera:
                self._per_camera[key] = replace(
                    self.detector, camera_height=key[0], expected_pitch_deg=key[1], expected_roll_deg=key[2]
                )
            detector = self._per_camera[key]
        return detector.road_mask(frame.depth, frame.K)


class LidarRoad:
    """Oracle road: pixels of Velodyne points within ``ground_tolerance`` of the LiDAR's ground plane."""

    missing_reason = Reason.NO_LIDAR

    def __init__(self, ground_tolerance: float = 0.10):
        self.ground_tolerance = ground_tolerance
        self.identity = "lidar" if ground_tolerance == 0.10 else f"lidar:{ground_tolerance}"

    def road_mask(self, frame: RoadFrame) -> np.ndarray | None:
        if frame.frames is None or frame.index is None:
            return None  # a failed frame of its own: Reason.NO_LIDAR
        frames, i = frame.in_data_set()
        scan = frames.velodyne(i) if frames.has_velodyne(i) else None
        if scan is None:
            return None
        ground = lidar_ground(scan, frames.calibration(i), ground_tolerance=self.ground_tolerance)
        return resize_mask(ground.ground_mask, frame.depth.shape)


class MaskFolderRoad(RoadSource, PerFrameFiles):
    """Road masks from files named like the frames (``MaskFolder``); their content keys the cache."""

    missing_reason = Reason.NO_ROAD_MASK

    def __init__(self, folder: MaskFolder):
        self.mask_folder = folder
        self.identity = f"masks:{folder.road_class}"

    def road_mask(self, frame: RoadFrame) -> np.ndarray:
        mask = self.mask_folder.mask(frame.in_data_set()[1])
        return mask if mask.shape == frame.depth.shape else resize_mask(mask, frame.depth.shape)

    def frame_file(self, index: int) -> Path | None:
        return self.mask_folder.frame_file(index)


class LabelRoad:
    """Oracle road from the synthetic world's true labels (``roadscale synth`` output under ``root``)."""

    missing_reason = Reason.NO_ROAD_MASK

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.identity = "labels"

    def road_mask(self, frame: RoadFrame) -> np.ndarray:
        frames, index = frame.in_data_set()
        return resize_mask(read_road_mask(self.root, frames.entries[index]), frame.depth.shape)


def as_road_source(source) -> RoadSource:
    """``source`` itself if it follows the protocol, else the adapter for a ``GroundDetector`` or a
    segmenter (``road_mask(image)``)."""
    if isinstance(source, RoadSource):
        return source
    if isinstance(source, GroundDetector):
        return GroundRoad(source)
    if callable(getattr(source, "road_mask", None)):
        return SegmenterRoad(source, identity=f"segmenter:{type(source).__name__}")
    raise TypeError(f"{type(source).__name__} is not a road source (no road_mask)")


def road_source_from_spec(
    spec: str,
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    device: str = "cpu",
    say=None,
    backend: str = "torch",
) -> RoadSource:
    """The road source an option names: ``ground``, ``lidar``, a network ``KIND:PATH[@HxW]``, or a bare
    downloadable ``KIND`` (``say`` is told the weights' licence when they are downloaded)."""
    parsed = parse_road_spec(spec)
    if parsed.kind == "ground":
        return GroundRoad(GroundDetector(camera_height=camera_height))
    if parsed.kind == "lidar":
        return LidarRoad()
    from .networks.segmentation import load_road_model

    return SegmenterRoad(
        load_road_model(spec, device=device, say=say, backend=backend), road_spec_fingerprint(spec)
    )
