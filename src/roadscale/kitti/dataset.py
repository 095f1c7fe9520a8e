"""One reader for the frames of a split, whatever KITTI layout each line lives in.

A split line whose date folder under ``raw_root`` holds ``calib_cam_to_cam.txt``
is a raw frame; a line whose folder under ``object_root`` holds ``calib/`` is
an object-benchmark frame. For each frame: the image, the calibration of its
camera, the Velodyne scan (when there is one) and the ground-truth depth.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from ..io import InputError, read_rgb
from .calib import CameraCalibration, load_object_calibration, load_raw_calibration
from .split import KittiObjectLayout, KittiRawLayout, SplitEntry
from .velodyne import depth_map_from_velodyne, load_velodyne_points

__all__ = ["KittiFrames", "GT_KINDS"]

#: "forward": Monodepth2's protocol (Velodyne forward range x); "camera_z": projective depth.
GT_KINDS = ("forward", "camera_z")


@dataclass
class _Resolved:
    layout: str
    calib: CameraCalibration
    image_path: Path
    velodyne_path: Path | None
    projected_path: Path | None


class KittiFrames:
    """Frames of a split in the raw and/or object layouts.

    Args:
        entries: the split's lines.
        raw_root: KITTI raw root (holding ``2011_09_26/...``), optional.
        object_root: KITTI object root (holding ``training/...``), optional.
        gt_kind: "forward" (Monodepth2, default) or "camera_z".
    """

    def __init__(
        self,
        entries: list[SplitEntry],
        raw_root: str | os.PathLike | None = None,
        object_root: str | os.PathLike | None = None,
        gt_kind: str = "forward",
    ):
        if raw_root is None and object_root is None:
            raise InputError("give a KITTI raw root and/or a KITTI object root")
        if gt_kind not in GT_KINDS:
            raise InputError(f"ground-truth kind must be one of {GT_KINDS}, got {gt_kind!r}")
        self.entries = list(entries)
        self.raw = KittiRawLayout(raw_root) if raw_root is not None else None
        self.object = KittiObjectLayout(object_root) if object_root is not None else None
        self.gt_kind = gt_kind
        self._cache: dict[int, _Resolved] = {}

    def __len__(self) -> int:
        return len(self.entries)

    def _resolve(self, i: int) -> _Resolved:
        if i in self._cache:
            return self._cache[i]
        entry = self.entries[i]
        raw_calib = self.raw.calib_dir(entry) / "calib_cam_to_cam.txt" if self.raw else None
        obj_calib = self.object.root / entry.folder / "calib" if self.object else None
        if raw_calib is not None and raw_calib.is_file():
            calib = load_raw_calibration(raw_calib.parent, entry.camera)
            velo = self.raw.drive_dir(entry) / "velodyne_points" / "data" / f"{entry.frame:010d}.bin"
            resolved = _Resolved(
                "raw",
                calib,
                self.raw.image_path(entry),
                velo if velo.is_file() else None,
                self.raw.projected_depth_path(entry),
            )
        elif obj_calib is not None and obj_calib.is_dir():
            image_path = self.object.image_path(entry)
            with Image.open(image_path) as im:
                size = (im.height, im.width)
            calib = load_object_calibration(self.object.calib_path(entry), size, entry.camera)
            resolved = _Resolved("object", calib, image_path, self.object.velodyne_path(entry), None)
        else:
            where = [str(p) for p in (raw_calib, obj_calib) if p is not None]
            raise InputError(f"split line '{entry.line()}': no calibration at {' or '.join(where)}")
        self._cache[i] = resolved
        return resolved

    def calibration(self, i: int) -> CameraCalibration:
        return self._resolve(i).calib

    def image_size(self, i: int) -> tuple[int, int]:
        return self._resolve(i).calib.image_size

    def image(self, i: int) -> np.ndarray:
        return read_rgb(self._resolve(i).image_path)

    def image_path(self, i: int) -> Path:
        return self._resolve(i).image_path

    def input_files(self, i: int) -> list[Path]:
        """Every file frame i's numbers depend on: image, scan or projected depth, calibration."""
        resolved = self._resolve(i)
        entry = self.entries[i]
        files = [resolved.image_path, resolved.velodyne_path, resolved.projected_path]
        if resolved.layout == "raw":
            calib_dir = self.raw.calib_dir(entry)
            files += [calib_dir / "calib_cam_to_cam.txt", calib_dir / "calib_velo_to_cam.txt"]
        else:
            files.append(self.object.calib_path(entry))
        return [f for f in files if f is not None]

    def has_velodyne(self, i: int) -> bool:
        """Whether frame i has a Velodyne scan (without reading it)."""
        return self._resolve(i).velodyne_path is not None

    def velodyne(self, i: int) -> np.ndarray | None:
        path = self._resolve(i).velodyne_path
        return None if path is None else load_velodyne_points(path)

    def ground_truth(self, i: int) -> tuple[np.ndarray, str]:
        """(H, W) metres and where it came from ("velodyne" or "proj_depth").

        Frames without a scan use packnet-sfm's projected ``proj_depth`` .npz
        (camera z), as drive 0023 in ../shared has.
        """
        resolved = self._resolve(i)
        if resolved.velodyne_path is not None:
            points = load_velodyne_points(resolved.velodyne_path)
            depth = depth_map_from_velodyne(points, resolved.calib, self.gt_kind == "forward")
            return depth, "velodyne"
        if resolved.projected_path is not None:
            try:
                with np.load(resolved.projected_path) as data:
                    depth = np.asarray(data["velodyne_depth"], dtype=np.float64)
            except (KeyError, ValueError, OSError) as exc:
                raise InputError(f"{resolved.projected_path}: unreadable projected depth ({exc})") from None
            if depth.shape != resolved.calib.image_size:
                raise InputError(
                    f"{resolved.projected_path}: depth is {depth.shape}, the image is "
                    f"{resolved.calib.image_size}"
                )
            return depth, "proj_depth"
        entry = self.entries[i]
        raise InputError(f"split line '{entry.line()}': no Velodyne scan and no projected depth")
