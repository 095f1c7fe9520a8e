"""Split files in the Eigen format and where each line's files are in KITTI's layouts.

A raw-layout line: ``2011_09_26/2011_09_26_drive_0002_sync 0000000069 l``
(folder, frame index, side l = image_02 / r = image_03). An object-layout
line: ``training 000001 l`` (the folder under the object root, the frame id).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..io import InputError, write_text
from .calib import CAMERA_OF_SIDE

__all__ = ["SplitEntry", "read_split_file", "write_split_file", "KittiRawLayout", "KittiObjectLayout"]


@dataclass(frozen=True)
class SplitEntry:
    """One line of a split file."""

    folder: str
    frame: int
    side: str = "l"

    @property
    def camera(self) -> int:
        return CAMERA_OF_SIDE[self.side]

    @property
    def name(self) -> str:
        """A file-name-safe identifier, unique within a split."""
        return f"{self.folder.replace('/', '_')}_{self.frame:010d}_{self.side}"

    def line(self) -> str:
        return f"{self.folder} {self.frame:010d} {self.side}"


def read_split_file(path: str | os.PathLike) -> list[SplitEntry]:
    """Entries of an Eigen-format split file; InputError naming the line on a malformed one."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: split file not found")
    entries = []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(
            f"{path}: not a text split file (binary content); expected 'folder frame [l|r]' lines"
        ) from None
    if "\x00" in text:
        raise InputError(f"{path}: not a text split file (NUL bytes); expected 'folder frame [l|r]' lines")
    for line_no, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) not in (2, 3) or not (parts[1].isascii() and parts[1].isdigit()):
            raise InputError(f"{path}:{line_no}: expected 'folder frame [l|r]', got {line.strip()!r}")
        side = parts[2] if len(parts) == 3 else "l"
        if side not in CAMERA_OF_SIDE:
            raise InputError(f"{path}:{line_no}: side must be 'l' or 'r', got {side!r}")
        entries.append(SplitEntry(parts[0], int(parts[1]), side))
    if not entries:
        raise InputError(f"{path}: split file has no entries")
    return entries


def write_split_file(path: str | os.PathLike, entries: list[SplitEntry]) -> None:
    write_text(path, "".join(e.line() + "\n" for e in entries))


class KittiRawLayout:
    """Paths of KITTI raw: ``<root>/<date>/<date>_drive_XXXX_sync/image_0X/data/<frame>.png|jpg``."""

    def __init__(self, root: str | os.PathLike, image_ext: str | None = None):
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(f"{self.root}: KITTI raw root folder not found")
        self.image_ext = image_ext

    def drive_dir(self, entry: SplitEntry) -> Path:
        return self.root / entry.folder

    def calib_dir(self, entry: SplitEntry) -> Path:
        """The date folder holding calib_cam_to_cam.txt and calib_velo_to_cam.txt."""
        return self.root / entry.folder.split("/")[0]

    def image_path(self, entry: SplitEntry) -> Path:
        folder = self.drive_dir(entry) / f"image_0{entry.camera}" / "data"
        exts = [self.image_ext] if self.image_ext else [".png", ".jpg"]
        for ext in exts:
            candidate = folder / f"{entry.frame:010d}{ext}"
            if candidate.is_file():
                return candidate
        raise InputError(f"split line '{entry.line()}': no image {folder}/{entry.frame:010d}{exts[0]}")

    def velodyne_path(self, entry: SplitEntry) -> Path:
        path = self.drive_dir(entry) / "velodyne_points" / "data" / f"{entry.frame:010d}.bin"
        if not path.is_file():
            raise InputError(f"split line '{entry.line()}': no Velodyne scan {path}")
        return path

    def projected_depth_path(self, entry: SplitEntry) -> Path | None:
        """packnet-sfm's ``proj_depth/velodyne/image_0X/<frame>.npz`` if present."""
        path = (
            self.drive_dir(entry)
            / "proj_depth"
            / "velodyne"
            / f"image_0{entry.camera}"
            / f"{entry.frame:010d}.npz"
        )
        return path if path.is_file() else None

    def frames_with_ground_truth(self, side: str = "l") -> list[SplitEntry]:
        """Every frame of every drive under the root that has a Velodyne scan or a projected depth.

        Drives are ``<date>/<date>_drive_XXXX_sync`` folders; the result is sorted by drive and frame.
        """
        camera = CAMERA_OF_SIDE[side]
        entries = []
        for drive in sorted(self.root.glob("*/*_drive_*_sync")):
            images = drive / f"image_0{camera}" / "data"
            if not images.is_dir():
                continue
            folder = f"{drive.parent.name}/{drive.name}"
            for image in sorted(images.iterdir()):
                if image.suffix not in (".png", ".jpg") or not image.stem.isdigit():
                    continue
                entry = SplitEntry(folder, int(image.stem), side)
                scan = drive / "velodyne_points" / "data" / f"{image.stem}.bin"
                if scan.is_file() or self.projected_depth_path(entry) is not None:
                    entries.append(entry)
        return entries


class KittiObjectLayout:
    """Paths of the object benchmark: ``<root>/<folder>/{image_2,velodyne,calib}/<frame>.*``."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(f"{self.root}: KITTI object root folder not found")

    def _path(self, entry: SplitEntry, sub: str, ext: str) -> Path:
        path = self.root / entry.folder / sub / f"{entry.frame:06d}{ext}"
        if not path.is_file():
            raise InputError(f"split line '{entry.line()}': no {sub} file {path}")
        return path

    def image_path(self, entry: SplitEntry) -> Path:
        return self._path(entry, f"image_{entry.camera}", ".png")

    def velodyne_path(self, entry: SplitEntry) -> Path:
        return self._path(entry, "velodyne", ".bin")

    def calib_path(self, entry: SplitEntry) -> Path:
        return self._path(entry, "calib", ".txt")
