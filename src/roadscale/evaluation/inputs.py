"""Per-frame inputs to an evaluation: predictions, road masks and stored ground truth.

Predictions:
- Monodepth2's ``--save_pred_disps`` file: an (N, h, w) array of scaled
  disparities in split order (``disparity``);
- a folder of per-frame ``.npy`` maps or KITTI 16-bit PNG depth, named
  ``<entry name>.npy`` or ``<index:06d>.npy`` (``.png``).
The user says whether files hold depth or disparity: nothing is guessed.

Ground truth exported by ``roadscale export-gt``: an ``.npz`` holding every
frame's valid pixels sparsely (no pickled ragged arrays).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import depth_from_disparity, read_depth_file, read_mask_png, write_bytes
from ..io.paths import file_sha256
from ..kitti.split import SplitEntry
from ..road_sources import PerFrameFiles

__all__ = [
    "PredictionSource",
    "MaskFolder",
    "GroundTruthFile",
    "export_ground_truth",
    "PRED_KINDS",
]

PRED_KINDS = ("depth", "disparity")


def _frame_file(folder: Path, entry: SplitEntry, index: int, exts: tuple[str, ...]) -> Path | None:
    for stem in (entry.name, f"{index:06d}", f"{entry.frame:010d}"):
        for ext in exts:
            path = folder / f"{stem}{ext}"
            if path.is_file():
                return path
    return None


class PredictionSource(PerFrameFiles):
    """Relative depth of every frame of a split, from a Monodepth2 array or a folder.

    Args:
        path: an ``.npy`` (N, h, w) file, or a folder of per-frame files.
        kind: "depth" or "disparity" (required).
        entries: the split's entries (their count must match an (N, h, w) file).
    """

    def __init__(self, path: str | os.PathLike, kind: str, entries: list[SplitEntry]):
        if kind not in PRED_KINDS:
            raise InputError(f"--pred-kind must be 'depth' or 'disparity', got {kind!r}")
        self.path = Path(path)
        self.kind = kind
        self.entries = entries
        self._stack = None
        if self.path.is_file():
            if self.path.suffix != ".npy":
                raise InputError(f"{self.path}: predictions must be an .npy array or a folder")
            try:
                self._stack = np.load(self.path, mmap_mode="r", allow_pickle=False)
            except (ValueError, OSError, EOFError) as exc:
                reason = "empty or cut off" if isinstance(exc, EOFError) or not str(exc) else exc
                raise InputError(f"{self.path}: not a readable .npy array ({reason})") from None
            if self._stack.dtype.kind not in "iuf":
                raise InputError(
                    f"{self.path}: holds {self._stack.dtype} values; predictions must be numbers"
                )
            if self._stack.ndim == 4 and self._stack.shape[1] == 1:
                self._stack = self._stack[:, 0]
            if self._stack.ndim != 3:
                raise InputError(f"{self.path}: expected (N, h, w) predictions, got {self._stack.shape}")
            if len(self._stack) != len(entries):
                raise InputError(
                    f"{self.path}: holds {len(self._stack)} predictions but the split has "
                    f"{len(entries)} lines"
                )
        elif not self.path.is_dir():
            raise InputError(f"{self.path}: no such predictions file or folder")

    def identity(self) -> str:
        """Changes when the predictions' content changes (for resumable caches)."""
        if self._stack is not None:
            return f"stack:{file_sha256(self.path)}:{self.kind}"
        return f"folder:{self.kind}"

    def frame_file(self, index: int) -> Path | None:
        """The per-frame file of frame ``index`` (None for an (N, h, w) array)."""
        if self._stack is not None:
            return None
        return _frame_file(self.path, self.entries[index], index, (".npy", ".png"))

    def depth(self, index: int) -> np.ndarray:
        """(h, w) relative depth of frame ``index`` (disparities inverted)."""
        if self._stack is not None:
            values = np.asarray(self._stack[index], dtype=np.float64)
        else:
            entry = self.entries[index]
            path = _frame_file(self.path, entry, index, (".npy", ".png"))
            if path is None:
                raise InputError(
                    f"{self.path}: no prediction for split line {index + 1} '{entry.line()}' "
                    f"(looked for {entry.name}.npy / {index:06d}.npy / .png)"
                )
            values = read_depth_file(path, self.kind)
        return depth_from_disparity(values) if self.kind == "disparity" else values


class MaskFolder:
    """Road masks as PNGs named like the predictions (non-zero = road, or a label image's class)."""

    def __init__(self, folder: str | os.PathLike, entries: list[SplitEntry], road_class: int | None = None):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise InputError(f"{self.folder}: road mask folder not found")
        self.entries = entries
        self.road_class = road_class

    def frame_file(self, index: int) -> Path | None:
        return _frame_file(self.folder, self.entries[index], index, (".png",))

    def mask(self, index: int) -> np.ndarray:
        entry = self.entries[index]
        path = self.frame_file(index)
        if path is None:
            raise InputError(f"{self.folder}: no road mask for split line {index + 1} '{entry.line()}'")
        return read_mask_png(path, self.road_class)


class GroundTruthFile:
    """Ground truth written by ``export_ground_truth``: sparse per-frame depth in one .npz."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{self.path}: ground-truth file not found")
        try:
            with np.load(self.path, allow_pickle=False) as data:
                self._shapes = data["shapes"]
                self._offsets = data["offsets"]
                self._index = data["index"]
                self._depth = data["depth"]
                self.lines = [str(s) for s in data["lines"]]
        except (KeyError, ValueError, OSError) as exc:
            raise InputError(f"{self.path}: not a roadscale ground-truth file ({exc})") from None

    def __len__(self) -> int:
        return len(self._shapes)

    def depth(self, index: int) -> np.ndarray:
        h, w = (int(v) for v in self._shapes[index])
        out = np.zeros(h * w)
        a, b = self._offsets[index], self._offsets[index + 1]
        out[self._index[a:b]] = self._depth[a:b]
        return out.reshape(h, w)


def export_ground_truth(path: str | os.PathLike, entries: list[SplitEntry], depth_of, progress=None) -> None:
    """Write every frame's ground truth (``depth_of(i) -> (H, W)``) to one sparse .npz, atomically."""
    shapes, offsets, index, values = [], [0], [], []
    iterator = range(len(entries)) if progress is None else progress(range(len(entries)))
    for i in iterator:
        depth = np.asarray(depth_of(i))
        flat = np.flatnonzero(depth > 0)
        shapes.append(depth.shape)
        index.append(flat.astype(np.int32))
        values.append(depth.ravel()[flat].astype(np.float64))
        offsets.append(offsets[-1] + len(flat))
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        shapes=np.array(shapes, dtype=np.int32),
        offsets=np.array(offsets, dtype=np.int64),
        index=np.concatenate(index) if index else np.zeros(0, np.int32),
        depth=np.concatenate(values) if values else np.zeros(0),
        lines=np.array([e.line() for e in entries]),
    )
    write_bytes(path, buffer.getvalue())
