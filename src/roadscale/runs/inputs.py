"""The inputs of a run: image files, folders, globs, KITTI drive folders, videos, ROS bags and live
streams, as one stream of frames (videos and bags decoded one frame at a time, a live stream's
newest frame taken each time: ``io.live``).

Each frame is a ``FrameItem`` with a stable ``name`` (its output files' stem), a ``key``
(the input's absolute path, content SHA-256, frame index and camera: a resumed run
reuses a frame only for the same key) and the ``group`` (sequence) it belongs to: the
folder of an image, the video of a video frame.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import InputError
from ..io import read_rgb
from ..io.bag import BAG_SUFFIXES, is_bag, iter_bag_frames, probe_bag
from ..io.images import probe_image
from ..io.live import OPEN_TIMEOUT_S, LiveSource, is_live_source, live_label
from ..io.paths import file_sha256, files_sha256
from ..io.video import VIDEO_EXTS, check_video_complete, is_video, iter_video_frames, probe_video

__all__ = [
    "IMAGE_EXTS",
    "InputFile",
    "FrameItem",
    "VideoSelection",
    "discover_inputs",
    "check_inputs",
    "input_names",
    "iter_frames",
    "camera_identity",
    "estimate_frames",
]

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


@dataclass(frozen=True)
class InputFile:
    """One input: an image, a video, a ROS bag or a live stream (``kind`` "image", "video", "bag" or
    "live"; a ROS 2 bag is its folder). A live stream's ``path`` is a name made from its address
    (``live_input_name``: its frames' output names and the key of its camera), the stream itself
    ``live``, open since ``discover_inputs``."""

    path: Path
    kind: str
    live: LiveSource | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class VideoSelection:
    """Which frames of a video or bag: every Nth, from ``start`` to ``end`` seconds (None: to the
    end); of a bag, the image ``topic`` and the ``info_topic`` of its CameraInfo (None: found as
    ``io.bag.probe_bag`` finds them)."""

    every: int = 1
    start: float = 0.0
    end: float | None = None
    topic: str | None = None
    info_topic: str | None = None


@dataclass
class FrameItem:
    """One frame of the stream (see the module docstring); ``rgb`` is None until ``load``."""

    name: str
    path: Path
    key: str
    group: str
    camera: Camera
    index: int | None = None
    timestamp: float | None = None
    rgb: np.ndarray | None = None
    #: A live stream's frame: when it was decoded (``time.monotonic()``) and how many frames the
    #: stream dropped before it (``io.live``); None for files.
    captured: float | None = None
    dropped_before: int | None = None

    def load(self) -> np.ndarray:
        if self.rgb is None:
            self.rgb = read_rgb(self.path)
        return self.rgb


def discover_inputs(
    inputs: list[str], cam: int = 2, live: bool = False, stream_timeout: float = OPEN_TIMEOUT_S
) -> tuple[list[InputFile], Path | None]:
    """Images and videos of the inputs (files, folders, globs, KITTI drive folders), each once, in order.

    ``live``: whether live streams (``io.live.is_live_source``: a URL, /dev/video*, a named pipe)
    are taken; each is opened now, waiting at most ``stream_timeout`` seconds for it to open and for
    each frame after. Without ``live`` a live stream is refused in one line.
    Returns them and a KITTI ``calib_cam_to_cam.txt`` found beside a drive folder (or None).
    """
    found: list[InputFile] = []
    calib = None
    seen: set[str] = set()
    for item in inputs:
        if is_live_source(item):
            if not live:
                raise InputError(
                    f"{live_label(item)}: a live stream; `roadscale predict` reads one, this verb needs "
                    "recorded frames (record the stream to a video file first)"
                )
            if item not in seen:
                seen.add(item)
                source = LiveSource(item, stream_timeout, stream_timeout)
                found.append(InputFile(Path(live_input_name(item)), "live", source))
            continue
        files, drive_calib = _files_of(item, cam)
        calib = drive_calib or calib
        for file in files:
            key = os.path.realpath(file)
            if key not in seen:  # the same file given twice is one input
                seen.add(key)
                found.append(InputFile(file, _kind_of(file)))
    return found, calib


def live_input_name(source: str) -> str:
    """A live stream's input name: its address (password left out) in letters, digits, - and _."""
    return re.sub(r"[^A-Za-z0-9-]+", "_", live_label(source)).strip("_") or "live"


def _kind_of(path: Path) -> str:
    return "bag" if is_bag(path) else "video" if is_video(path) else "image"


def input_sha256(path: Path) -> str:
    """The content digest of an input: its file's, or a ROS 2 bag folder's files' together."""
    if path.is_dir():
        return files_sha256(sorted(p for p in path.rglob("*") if p.is_file()))
    return file_sha256(path)


def _files_of(item: str, cam: int) -> tuple[list[Path], Path | None]:
    """The frames one argument names (a glob, a folder or KITTI drive folder, a file), and a KITTI
    drive's calibration beside it."""
    path = Path(item)
    if any(c in item for c in "*?["):
        suffixes = IMAGE_EXTS + VIDEO_EXTS + BAG_SUFFIXES
        matches = sorted(Path(p) for p in glob.glob(item) if p.lower().endswith(suffixes))
        if not matches:
            raise InputError(f"{item}: the pattern matches no image, video or bag")
        return matches, None
    if path.is_dir() and is_bag(path):  # a ROS 2 bag: a folder with its metadata.yaml
        return [path], None
    if path.is_dir():
        return _folder_files(path, cam)
    if path.is_file():
        return [path], None
    if path.is_symlink():
        raise InputError(f"{item}: a link to {os.readlink(path)}, which does not exist")
    if path.exists():
        raise InputError(f"{item}: not a regular file (a pipe or device); give an image, video or folder")
    raise InputError(f"{item}: no such image, video, bag, folder or pattern")


def _folder_files(path: Path, cam: int) -> tuple[list[Path], Path | None]:
    """A folder's images (else its videos), or a KITTI drive folder's camera ``cam`` and calibration."""
    data = path / f"image_0{cam}" / "data"
    folder = data if data.is_dir() else path
    beside = path.parent / "calib_cam_to_cam.txt"
    calib = beside if data.is_dir() and beside.is_file() else None
    found = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTS)
    found = found or sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_EXTS)
    if not found:
        kinds = f"images ({'/'.join(IMAGE_EXTS)}) or videos ({'/'.join(VIDEO_EXTS)})"
        raise InputError(f"{path}: no {kinds} in this folder")
    return found, calib


def check_inputs(
    files: list[InputFile],
    end: float | None = None,
    start: float = 0.0,
    topic: str | None = None,
    info_topic: str | None = None,
) -> dict[Path, tuple]:
    """Read every input's header (a bad file fails the run before anything is written); a video
    also has its end checked (``io.video.check_video_complete``) and must last past ``start``
    (``start``, ``end``: --start and --end, seconds); a bag has its image topic chosen
    (``topic``, ``info_topic``: --topic and --camera-info-topic) and its first image read.

    Returns {path: (height, width)} of every input (a video's or bag's frame size).
    """
    sizes: dict[Path, tuple] = {}
    for file in files:
        if file.live is not None:
            sizes[file.path] = file.live.size
        elif file.kind == "bag":
            sizes[file.path] = probe_bag(file.path, topic, info_topic).size
        elif file.kind == "video":
            info = probe_video(file.path)
            if info.duration_s is not None and start >= info.duration_s:
                raise InputError(
                    f"{file.path}: --start {start:g} s is past the video's end ({info.duration_s:.2f} s)"
                )
            check_video_complete(file.path, end)
            sizes[file.path] = (info.height, info.width)
        else:
            sizes[file.path] = probe_image(file.path)
    return sizes


def input_names(paths: list[Path]) -> list[str]:
    """Output names of inputs: the file stems, qualified by their folders where two stems collide."""
    stems = [p.stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    names = [
        f"{p.parent.parent.parent.name}_{p.parent.parent.name}_{p.stem}"
        if p.parent.name == "data"
        else f"{p.parent.name}_{p.stem}"
        for p in paths
    ]
    if len(set(names)) != len(names):
        names = [f"{k:06d}_{p.stem}" for k, p in enumerate(paths)]
    return names


def camera_identity(camera: Camera) -> str:
    """A short hash of everything in a camera that changes a number."""
    text = json.dumps(camera.as_dict(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def iter_frames(
    files: list[InputFile],
    camera_for: Callable[[Path, tuple[int, int]], Camera],
    sizes: dict[Path, tuple],
    selection: VideoSelection = VideoSelection(),  # noqa: B008 (frozen)
    names: list[str] | None = None,
) -> Iterator[FrameItem]:
    """Every frame of the inputs, in order; images are read on ``load``, videos decoded as they go.

    ``names``: the inputs' output names (default ``input_names`` of their paths).
    """
    names = names or input_names([f.path for f in files])
    for file, name in zip(files, names, strict=True):
        camera = camera_for(file.path, sizes[file.path])
        if file.live is not None:
            yield from _live_items(file.live, file.path, name, camera, selection.end)
            continue
        base = f"{os.path.abspath(file.path)}|{input_sha256(file.path)}|{camera_identity(camera)}"
        if file.kind == "image":
            yield FrameItem(name, file.path, base, str(file.path.parent), camera)
            continue
        if file.kind == "bag":
            yield from _bag_items(file.path, name, base, camera, selection)
            continue
        frames = iter_video_frames(file.path, selection.every, selection.start, selection.end)
        for index, time, rgb in frames:
            yield FrameItem(
                f"{name}_{index:06d}",
                file.path,
                f"{base}|{index}",
                str(file.path),
                camera,
                index=index,
                timestamp=round(time, 6),
                rgb=rgb,
            )


def _bag_items(path: Path, name: str, base: str, camera: Camera, selection: VideoSelection):
    """The frames of one bag (its image topic's messages, stamped by their headers)."""
    topic = probe_bag(path, selection.topic, selection.info_topic).topic
    frames = iter_bag_frames(path, topic, selection.every, selection.start, selection.end)
    for index, stamp, rgb in frames:
        yield FrameItem(
            f"{name}_{index:06d}",
            path,
            f"{base}|{topic}|{index}",
            str(path),
            camera,
            index=index,
            timestamp=round(stamp, 9),
            rgb=rgb,
        )


def _live_items(source: LiveSource, path: Path, name: str, camera: Camera, end: float | None):
    """A live stream's frames, the newest each time, until it ends, is stopped, or ``end`` seconds
    of stream after the first frame taken (then it is stopped). A frame's key is never an earlier
    run's: a live run is not resumed."""
    base = f"live|{source.label}|{source.opened_at}|{camera_identity(camera)}"
    for frame in source.frames(until=end):
        yield FrameItem(
            f"{name}_{frame.index:06d}",
            path,
            f"{base}|{frame.index}",
            str(path),
            camera,
            index=frame.index,
            timestamp=frame.time_s,
            rgb=frame.rgb,
            captured=frame.captured,
            dropped_before=frame.dropped_before,
        )


def estimate_frames(files: list[InputFile], selection: VideoSelection) -> int | None:
    """How many frames the stream will have (for a progress bar), or None if a video does not say."""
    total = 0
    for file in files:
        if file.kind == "live":
            return None  # as many as come
        if file.kind == "image":
            total += 1
            continue
        if file.kind == "bag":
            if selection.start > 0 or selection.end is not None:
                return None  # the stamps decide: not counted before decoding
            total += -(-probe_bag(file.path, selection.topic, selection.info_topic).count // selection.every)
            continue
        info = probe_video(file.path)
        count = info.frames or (round(info.duration_s * info.fps) if info.duration_s else 0)
        if not count:
            return None
        first = round(selection.start * info.fps)
        last = count if selection.end is None else min(count, round(selection.end * info.fps))
        total += max(0, -(-(last - first) // selection.every))
    return total
