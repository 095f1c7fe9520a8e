"""Which camera each input has: its own camera file beside it, else the run's camera.

For an image, ``camera.yaml`` (or ``.yml``/``.xml``/``.json``: a nuScenes record as it is) in
its folder; for a video ``drive.mp4``, ``drive.yaml`` (``.yml``/``.xml``; not ``.json``, which
dashcams write their telemetry to) beside it, else its folder's ``camera.yaml``. Otherwise the
run's camera: a camera file (``--camera``), pixel intrinsics of the images as they are
(``--intrinsics``), or a KITTI calibration (``--calib``, or the one beside a KITTI drive folder).
Options given on the command line (camera height, mounting pitch and roll, the bonnet's row)
override what the files say.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..camera import Camera, read_camera_file
from ..camera.files import camera_from_mapping
from ..errors import InputError
from ..io.bag import is_bag, probe_bag
from ..io.video import is_video
from ..nominal import NOMINAL_CAMERA_HEIGHT

__all__ = ["CameraChooser", "CameraOverrides", "CameraUse", "camera_file_beside"]

_SUFFIXES = (".yaml", ".yml", ".xml")


def camera_file_beside(path: Path) -> Path | None:
    """The camera file that belongs to one input, if there is one (module docstring). A live
    stream's input (``runs.inputs``: a name, not a file) has none: a camera.yaml in the working
    folder is not its own."""
    if not path.exists():
        return None
    one_file = is_video(path) or is_bag(path)  # a video's or bag's own: drive.yaml beside drive.mp4
    candidates = [path.with_suffix(s) for s in _SUFFIXES] if one_file else []
    candidates += [path.parent / f"camera{s}" for s in (*_SUFFIXES, ".json")]
    return next((c for c in candidates if c.is_file()), None)


@dataclass(frozen=True)
class CameraUse:
    """What an input's camera came from (for the manifest and the log).

    Attributes:
        camera: the ``Camera`` used (at the input's size, overrides applied).
        source: the camera file, or ``--intrinsics``.
        nominal: fields neither the file nor an option gave, so they got the nominal value
            (``camera_height``: 1.65 m; ``pitch_deg``/``roll_deg``: level).
        resized_from: (width, height) the camera file was for, when it was rescaled to the input.
    """

    camera: Camera
    source: str
    nominal: tuple[str, ...] = ()
    resized_from: tuple[int, int] | None = None

    def notes(self) -> list[str]:
        """Every default this camera took, one sentence each (the log says them once a camera)."""
        out = []
        if "camera_height" in self.nominal:
            out.append(
                f"{self.source} gives no camera height, so {NOMINAL_CAMERA_HEIGHT:g} m (KITTI's) is "
                "used: give camera_height (a tape measure, or roadscale calibrate-height) or "
                "--camera-height, or the metres are off by the ratio"
            )
        mounting = [k for k in ("pitch_deg", "roll_deg") if k in self.nominal]
        if mounting:
            out.append(f"{self.source} gives no {' or '.join(mounting)}: taken as level (0)")
        if self.resized_from is not None:
            w, h = self.resized_from
            size = f"{self.camera.width}x{self.camera.height}"
            out.append(
                f"{self.source} is for {w}x{h} images; rescaled to the {size} frames (a resized "
                "copy of the same view: a crop would need its own camera file)"
            )
        return out

    def record(self) -> dict:
        """The manifest's entry: the camera's fields and where they came from."""
        return {
            "source": self.source, "camera": self.camera.as_dict(), "nominal": list(self.nominal),
            "resized_from": list(self.resized_from) if self.resized_from else None,
        }  # fmt: skip


@dataclass(frozen=True)
class CameraOverrides:
    """What the command line sets on every input's camera (None: the camera's own value).

    Attributes:
        camera_height: metres above the road.
        pitch_deg, roll_deg: the mounting, degrees.
        bonnet_row: the first image row of the car's own bonnet, in the images as they are.
    """

    camera_height: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    bonnet_row: int | None = None

    def given(self) -> dict:
        """The fields given, by ``Camera`` field name."""
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass
class CameraChooser:
    """``chooser(path, (H, W))`` -> the ``Camera`` of that input.

    Args:
        camera_file: the run's camera file (``--camera``), or None.
        K: (3, 3) pixel intrinsics of the images as they are (``--intrinsics``), or None.
        kitti_calib: a KITTI calibration file and camera index, or None.
        overrides: the command line's camera height, mounting and bonnet row.
        beside: look for a camera file beside each input.
        bag_topics: (image topic, CameraInfo topic) of bag inputs (None: found in the bag): a bag
            with no camera file given takes its CameraInfo.
    """

    camera_file: Path | None = None
    K: np.ndarray | None = None
    kitti_calib: tuple[Path, int] | None = None
    overrides: CameraOverrides = CameraOverrides()
    beside: bool = True
    bag_topics: tuple[str | None, str | None] = (None, None)
    _cache: dict = field(default_factory=dict, repr=False)
    #: What each input's camera came from, by input path (filled as inputs are asked for).
    used: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        given = [x is not None for x in (self.camera_file, self.K, self.kitti_calib)]
        if sum(given) > 1:
            raise InputError("give one of --camera, --intrinsics and --calib")
        if self.camera_file is not None:  # checked now, even if every input has its own camera
            try:
                read_camera_file(self.camera_file)
            except InputError as exc:
                if "does not store the image size" not in str(exc):
                    raise

    def _read(self, path: Path, size, cam: int = 2) -> tuple[Camera, tuple[str, ...]]:
        key = (os.path.realpath(path), cam, size)
        if key not in self._cache:
            nominal: list[str] = []
            camera = read_camera_file(
                path, cam=cam, image_size=size, defaults=self.overrides.given(), nominal=nominal
            )
            self._cache[key] = camera, tuple(nominal)
        return self._cache[key]

    def _bag_camera(self, path: Path) -> tuple[Camera, tuple[str, ...], str]:
        """The camera of a bag's CameraInfo topic (``io.bag.probe_bag``), or an error saying there is none."""
        info = probe_bag(path, *self.bag_topics)
        if info.camera_info is None:
            raise InputError(
                f"{path}: the bag has no CameraInfo for {info.topic}; give --camera-info-topic, or "
                "--camera FILE / --intrinsics fx,fy,cx,cy"
            )
        source = f"{path}:{info.info_topic}"
        nominal: list[str] = []
        camera = camera_from_mapping(info.camera_info, source, self.overrides.given(), nominal)
        return camera, tuple(nominal), source

    def __call__(self, path: Path, size: tuple[int, int]) -> Camera:
        own = camera_file_beside(path) if self.beside else None
        if own is not None:
            (camera, nominal), source = self._read(own, size), str(own)
        elif self.camera_file is not None:
            (camera, nominal), source = self._read(self.camera_file, size), str(self.camera_file)
        elif self.kitti_calib is not None:
            (camera, nominal), source = (
                self._read(self.kitti_calib[0], size, self.kitti_calib[1]),
                str(self.kitti_calib[0]),
            )
        elif self.K is not None:
            defaults = {"camera_height": NOMINAL_CAMERA_HEIGHT, "pitch_deg": 0.0, "roll_deg": 0.0}
            camera, source = Camera.from_K(self.K, size, **defaults, name="--intrinsics"), "--intrinsics"
            nominal = tuple(k for k in defaults if k not in self.overrides.given())
        elif is_bag(path):
            camera, nominal, source = self._bag_camera(path)
        else:
            raise InputError(
                f"{path}: no camera; give --camera FILE (README, 'Your own camera'), --intrinsics "
                "fx,fy,cx,cy or --calib FILE, or put a camera.yaml beside the images"
            )
        resized_from = None if camera.size == tuple(size) else (camera.width, camera.height)
        camera = camera.for_image(size, source=str(path))
        values = self.overrides.given()
        if values:  # after for_image: --bonnet-row is a row of the images as they are
            try:
                camera = replace(camera, **values)
            except InputError as exc:
                raise InputError(f"{path}: {exc}") from None
        self.used[Path(path)] = CameraUse(camera, source, nominal, resized_from)
        return camera
