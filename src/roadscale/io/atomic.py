"""Atomic file writes: write to a temporary file beside the target, then rename over it.

A reader (or an interrupted run) never sees half a file: the target either
keeps its old content or has the complete new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

__all__ = ["atomic_open", "write_json", "write_text", "save_npy", "write_bytes"]


def _default_mode() -> int:
    # mkstemp makes 0600 files; an output should get the permissions open() would give it.
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _default_mode()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", durable: bool = True) -> Iterator[IO]:
    """Open a temporary file for writing that replaces ``path`` when the block exits cleanly.

    ``durable`` also flushes the file to the disk before the rename (survives a
    power cut); bulk writers of many small files may skip it: the rename alone
    already guarantees that no reader sees a partial file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            if durable:
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_bytes(path: str | os.PathLike, data: bytes, durable: bool = True) -> None:
    with atomic_open(path, "wb", durable) as f:
        f.write(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_open(path, "w") as f:
        f.write(text)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_json(path: str | os.PathLike, data, indent: int = 2) -> None:
    """JSON with numpy scalars and arrays converted; NaN written as null."""
    text = json.dumps(_nan_to_none(data), indent=indent, default=_json_default, allow_nan=False)
    write_text(path, text + "\n")


def _nan_to_none(value):
    if isinstance(value, float | np.floating) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nan_to_none(v) for v in value]
    return value


def save_npy(path: str | os.PathLike, array: np.ndarray, durable: bool = True) -> None:
    with atomic_open(path, "wb", durable) as f:
        np.save(f, np.asarray(array), allow_pickle=False)
