"""Atomic file writes: write to a temporary file beside the target, then rename over it.

A reader (or an interrupted run) never sees half a file: the target either
keeps its old content or has the complete new one.

Temporary files are named ``.NAME.TAG.RANDOM.tmp``. Inside a run folder
(``run_temp_tag``, set by ``io.run_folder``) the tag carries that run's id, so a
resumed run removes the temporary files its own interrupted run left and never
a file of anyone else's; elsewhere the tag is ``roadscale``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

from ..errors import OutputError

__all__ = [
    "atomic_open", "write_json", "write_text", "save_npy", "write_bytes", "run_temp_tag", "temp_tag_for",
    "temp_file_pattern", "write_failure",
]  # fmt: skip

#: Absolute run folder -> the tag of its temporary files (``run_temp_tag``).
_RUN_TAGS: dict[Path, str] = {}
_DEFAULT_TAG = "roadscale"


def temp_file_pattern(run_id: str) -> str:
    """The glob of the temporary files a run with ``run_id`` writes (in any folder)."""
    return f".*.rs-{run_id}.*.tmp"


@contextlib.contextmanager
def run_temp_tag(folder: str | os.PathLike, run_id: str) -> Iterator[None]:
    """Within the block, temporary files under ``folder`` carry ``run_id`` in their names."""
    key = Path(os.path.abspath(folder))
    _RUN_TAGS[key] = f"rs-{run_id}"
    try:
        yield
    finally:
        _RUN_TAGS.pop(key, None)


def temp_tag_for(path: str | os.PathLike) -> str:
    """The tag of a temporary file written for ``path``: its run folder's, else ``roadscale``."""
    if _RUN_TAGS:
        for parent in Path(os.path.abspath(path)).parents:
            tag = _RUN_TAGS.get(parent)
            if tag is not None:
                return tag
    return _DEFAULT_TAG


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
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{temp_tag_for(path)}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            if durable:
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, FileNotFoundError | PermissionError):
            raise write_failure(path, exc) from None
        raise


def write_failure(path: str | os.PathLike, exc: OSError) -> OutputError:
    """The one-line error of a write that failed part-way (a full disk, a quota, an I/O error):
    it names the file (numpy and the OS do not) and says that what was written before stays valid."""
    reason = exc.strerror or " ".join(str(exc).split()) or exc.__class__.__name__
    if exc.errno == errno.ENOSPC or "requested and" in str(exc):  # numpy's words for a short write
        reason = "no space left on the device"
    return OutputError(
        f"{path}: could not be written ({reason}); the files finished before it are complete: free some "
        "space (or choose another place) and rerun with --resume"
    )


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
