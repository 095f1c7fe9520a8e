"""Checks of output paths before any work starts, and content fingerprints of input files.

Every command checks its outputs up front (``check_output_file``,
``check_output_folder``) so that a run that cannot write its results fails
before a model loads, and an output never replaces one of its own inputs.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..errors import OutputError
from .atomic import temp_file_pattern

__all__ = [
    "check_output_file",
    "check_output_folder",
    "file_sha256",
    "files_sha256",
    "road_spec_fingerprint",
    "same_file",
    "remove_stray_temp_files",
]

_CHUNK = 1 << 20


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file (links and relative paths resolved); False if one is missing."""
    a, b = Path(a), Path(b)
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _check_writable_folder(folder: Path, option: str, target: Path) -> None:
    """Probe with a real temporary file: permission bits say nothing for root or a read-only mount."""
    if not folder.is_dir():
        raise OutputError(f"{option} {target}: {folder} is a file, so nothing can be created under it")
    try:
        fd, probe = tempfile.mkstemp(prefix=".roadscale-probe.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(
            f"{option} {target}: cannot write in {folder} ({exc.strerror or exc}); choose a writable place"
        ) from None


def check_output_file(
    path: str | os.PathLike,
    option: str,
    inputs: Iterable[str | os.PathLike] = (),
    suffixes: tuple[str, ...] | None = None,
) -> Path:
    """Check that ``path`` can be written as a file and is none of ``inputs``.

    Raises:
        OutputError: the path is a folder, lies under a file, cannot be
            written, has another suffix than ``suffixes``, or names an input.
    """
    path = Path(path)
    if path.is_dir():
        example = path / f"NAME{suffixes[0] if suffixes else ''}"
        raise OutputError(f"{option} {path}: is a folder; give a file name (such as {example})")
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}")
    for item in inputs:
        if item is not None and same_file(path, item):
            raise OutputError(f"{option} {path}: is also an input; writing it would destroy that input")
    _check_writable_folder(_nearest_existing(path.parent), option, path)
    return path


def _inside(path: Path, folder: Path) -> bool:
    try:
        Path(os.path.realpath(path)).relative_to(os.path.realpath(folder))
    except ValueError:
        return False
    return True


def check_output_folder(
    path: str | os.PathLike,
    option: str,
    inputs: Iterable[str | os.PathLike | None] = (),
    outputs: Iterable[str] = (),
) -> Path:
    """Check that ``path`` is (or can be created as) a writable folder that no input needs.

    Raises:
        OutputError: ``path`` is a file, cannot be written, is one of ``inputs``, or holds an
            input inside one of the folders the run writes (``outputs``, names in ``path``),
            where ``--overwrite`` would remove it.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file; give a folder (it is created if missing)")
    outputs = tuple(outputs)
    for item in inputs:
        if item is None:
            continue
        if same_file(path, item) or Path(item).is_file() and same_file(path, Path(item).parent):
            raise OutputError(
                f"{option} {path}: is also an input, or holds one ({Path(item).name}); give the outputs a "
                "folder of their own"
            )
        for name in outputs:
            if (path / name).exists() and _inside(Path(item), path / name):
                raise OutputError(
                    f"{option} {path}: the input {item} lies in {path / name}, which this run writes; "
                    "give the outputs another folder"
                )
    _check_writable_folder(_nearest_existing(path), option, path)
    return path


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's content."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def files_sha256(paths: Iterable[str | os.PathLike]) -> str:
    """One hex SHA-256 over several files' names and contents (a missing file counts as such)."""
    digest = hashlib.sha256()
    for path in paths:
        path = Path(path)
        digest.update(path.name.encode())
        digest.update(file_sha256(path).encode() if path.is_file() else b"missing")
    return digest.hexdigest()


def road_spec_fingerprint(spec: str | None) -> str:
    """Identity of a road source option (``ground``, ``lidar``, ``KIND:PATH[@HxW]``) by weights content."""
    if spec is None or ":" not in spec:
        return str(spec)
    kind, _, rest = spec.partition(":")
    path_text, _, size = rest.partition("@")
    path = Path(path_text)
    files = [path]
    if path.suffix == ".xml":
        files.append(path.with_suffix(".bin"))  # OpenVINO IR: the weights live beside the graph
    elif path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
    return f"{kind}@{size}:{files_sha256(files)}"


def remove_stray_temp_files(folder: str | os.PathLike, run_id: str, own: Iterable[str] = ()) -> int:
    """Delete the temporary files that run ``run_id``'s interrupted atomic writes left; how many.

    Only files named with that run's tag (``io.atomic.temp_file_pattern``) are touched: in
    ``folder`` itself, and recursively only inside the run's own output folders ``own`` (names in
    ``folder``), never in anything else under it.
    """
    pattern = temp_file_pattern(run_id)
    folder = Path(folder)
    candidates = list(folder.glob(pattern))
    for name in own:
        sub = folder / name
        if sub.is_dir() and not sub.is_symlink():
            candidates += sub.rglob(pattern)
    removed = 0
    for path in candidates:
        if path.is_file() and not path.is_symlink():
            path.unlink(missing_ok=True)
            removed += 1
    return removed
