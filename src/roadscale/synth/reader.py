"""Read back what ``write_sequence`` wrote beside the KITTI-layout files: labels, dense depth, truth."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from PIL import Image

from ..io import InputError
from ..kitti.split import SplitEntry
from .surfaces import LABELS

__all__ = ["read_labels", "read_road_mask", "read_dense_depth", "read_drive_truth"]


def _frame_file(root: str | os.PathLike, entry: SplitEntry, folder: str, suffix: str) -> Path:
    path = Path(root) / entry.folder / folder / f"{entry.frame:010d}{suffix}"
    if not path.is_file():
        raise InputError(f"{path}: not found (is {root} a folder written by `roadscale synth`?)")
    return path


def read_labels(root: str | os.PathLike, entry: SplitEntry) -> np.ndarray:
    """(H, W) uint8 Cityscapes train ids of a synthetic frame (road = ``LABELS['road']``)."""
    return np.asarray(Image.open(_frame_file(root, entry, "semantic", ".png")))


def read_road_mask(root: str | os.PathLike, entry: SplitEntry) -> np.ndarray:
    """(H, W) bool: the frame's true road pixels."""
    return read_labels(root, entry) == LABELS["road"]


def read_dense_depth(root: str | os.PathLike, entry: SplitEntry) -> np.ndarray:
    """(H, W) float32 exact depth (camera Z, metres; 0 = sky) of a synthetic frame."""
    return np.load(_frame_file(root, entry, "depth", ".npy"))


def read_drive_truth(root: str | os.PathLike, folder: str) -> dict[int, dict]:
    """Every frame's line of a drive's ``truth.jsonl`` (camera height, pitch, roll, road and window
    planes), keyed by frame number; ``folder`` is the drive, as in a split line."""
    path = Path(root) / folder / "truth.jsonl"
    if not path.is_file():
        raise InputError(f"{path}: not found (is {root} a folder written by `roadscale synth`?)")
    with open(path) as f:
        return {record["frame"]: record for record in map(json.loads, f)}
