"""Where the demo's frames come from: a freshly rendered synthetic drive, or real KITTI frames.

Both give the same things to the rest of the demo: ``KittiFrames`` (images,
intrinsics, sparse ground truth), the road source of the method (no ground
truth involved), an oracle road source, and, where the world knows it, the
dense true depth and the true road plane of each frame.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..ground import GroundDetector
from ..io import write_json
from ..kitti import KittiFrames, KittiRawLayout, SplitEntry, read_split_file
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..road_sources import GroundRoad, LabelRoad, LidarRoad, RoadSource, road_source_from_spec
from ..synth import drive_folder, read_dense_depth, read_drive_truth, write_sequence

__all__ = ["DemoData", "synthetic_data", "kitti_data", "DEFAULT_SEED"]

#: The held-out test drive of the shipped model (it trained on seeds 100-107, validated on 200).
DEFAULT_SEED = 300


@dataclass
class DemoData:
    """The frames and road sources of one demo run.

    Attributes:
        kind: "synthetic" or "kitti".
        description: one line for the report.
        frames: the frames (images, K, sparse ground truth in metres).
        road: the method's road source (no ground truth used); ``road_label`` names it in a few words.
        oracle: the road from ground truth (true labels or the LiDAR's ground); ``oracle_label``.
            Both are ``roadscale.road_sources`` sources (their ``identity`` keys the cache).
        dense_depth: ``dense_depth(i)`` (H, W) exact depth in metres (0 = none), or None.
        true_plane: ``true_plane(i)`` -> (normal (3,), offset m) of the true road under the
            window, camera coordinates, or None.
        camera_height: the nominal camera height the method assumes, metres.
    """

    kind: str
    description: str
    frames: KittiFrames
    road: RoadSource
    road_label: str
    oracle: RoadSource
    oracle_label: str
    dense_depth: Callable[[int], np.ndarray] | None = None
    true_plane: Callable[[int], tuple[np.ndarray, float]] | None = None
    camera_height: float = NOMINAL_CAMERA_HEIGHT


def synthetic_data(
    root: str | os.PathLike,
    seed: int = DEFAULT_SEED,
    num_frames: int = 100,
    size: tuple[int, int] = (192, 640),
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    workers: int | None = None,
    progress=None,
) -> DemoData:
    """Render (or reuse) the synthetic drive ``seed`` under ``root`` and describe it for the demo."""
    root = Path(root)
    entries = _reuse_or_render(root, seed, num_frames, size, camera_height, workers, progress)
    frames = KittiFrames(entries, raw_root=root)

    truths = read_drive_truth(root, drive_folder(seed))

    def true_plane(i):
        truth = truths[entries[i].frame]
        return np.asarray(truth["window_plane_normal"], float), float(truth["window_plane_offset"])

    return DemoData(
        kind="synthetic",
        description=f"synthetic drive, seed {seed} (held out from the shipped model's training), "
        f"{len(entries)} frames of {size[0]}x{size[1]}, sparse 64-beam LiDAR as ground truth",
        frames=frames,
        road=GroundRoad(GroundDetector(camera_height=camera_height)),
        road_label="ground detector",
        oracle=LabelRoad(root),
        oracle_label="true road labels (oracle)",
        dense_depth=lambda i: read_dense_depth(root, entries[i]),
        true_plane=true_plane,
        camera_height=camera_height,
    )


def _reuse_or_render(root, seed, num_frames, size, camera_height, workers, progress):
    """The drive's split entries, rendered now unless an earlier run rendered it with these options."""
    split = root / "splits" / f"synth_{seed:04d}.txt"
    record = root / f"render_{seed:04d}.json"
    options = {"seed": seed, "frames": num_frames, "size": list(size), "camera_height": camera_height}
    if split.is_file() and record.is_file():
        try:
            same = json.loads(record.read_text()) == options
        except (ValueError, OSError):
            same = False
        if same:
            return read_split_file(split)
    record.unlink(missing_ok=True)  # the record goes first: an interrupted render is never reused
    write_sequence(
        root, seed, num_frames, size, camera_height=camera_height, workers=workers, progress=progress
    )
    write_json(record, options)
    return [SplitEntry(drive_folder(seed), k, "l") for k in range(num_frames)]


def kitti_data(
    kitti_root: str | os.PathLike,
    split: str | os.PathLike | None = None,
    road_model: str | None = None,
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    max_frames: int | None = None,
) -> DemoData:
    """Real KITTI raw frames (ground truth: the Velodyne scans, or packnet-sfm's projected depth).

    Args:
        kitti_root: KITTI raw root (holding ``2011_09_26/...``).
        split: split file; default every frame under the root that has ground truth.
        road_model: a road segmentation network ``KIND:PATH[@HxW]``; default the ground detector.
        max_frames: keep only the first frames.
    """
    layout = KittiRawLayout(kitti_root)
    entries = read_split_file(split) if split is not None else layout.frames_with_ground_truth()
    if not entries:
        raise InputError(f"{kitti_root}: no frames with a Velodyne scan or projected depth were found")
    if max_frames:
        entries = entries[:max_frames]
    frames = KittiFrames(entries, raw_root=kitti_root)
    if road_model is not None:
        road = road_source_from_spec(road_model, camera_height)
        road_label = f"{road_model.split(':', 1)[0]} road segmentation"
    else:
        road = GroundRoad(GroundDetector(camera_height=camera_height))
        road_label = "ground detector"
    n_drives = len({e.folder for e in entries})
    return DemoData(
        kind="kitti",
        description=f"KITTI raw, {len(entries)} frames from {n_drives} drive(s) under {kitti_root}, "
        "Velodyne LiDAR as ground truth",
        frames=frames,
        road=road,
        road_label=road_label,
        oracle=LidarRoad(),  # frames without a scan: the oracle row skips them (no_lidar)
        oracle_label="LiDAR ground points (oracle)",
        camera_height=camera_height,
    )
