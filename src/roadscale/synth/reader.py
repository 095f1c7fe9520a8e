"""Read back what ``write_sequence`` wrote beside the KITTI-layout files: labels, dense depth, truth."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from PIL import Image

from ..io import InputError
from ..kitti.split import SplitEntry
from .world import LABELS

__all__ = ["read_labels", "read_road_mask", "read_dense_depth", "read_truth", "is_synthetic_root"]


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


def read_truth(root: str | os.PathLike, entry: SplitEntry) -> dict:
    """The frame's line of ``truth.jsonl``: camera height, pitch, roll, road and window planes."""
    path = Path(root) / entry.folder / "truth.jsonl"
    if not path.is_file():
        raise InputError(f"{path}: not found (is {root} a folder written by `roadscale synth`?)")
    with open(path) as f:
        for line in f:
            record = json.loads(line)
            if record["frame"] == entry.frame:
                return record
    raise InputError(f"{path}: has no frame {entry.frame}")


def is_synthetic_root(root: str | os.PathLike, entry: SplitEntry) -> bool:
    """Whether ``root`` holds the synthetic extras (labels, truth) for ``entry``'s drive."""
    drive = Path(root) / entry.folder
    return (drive / "truth.jsonl").is_file() and (drive / "semantic").is_dir()
