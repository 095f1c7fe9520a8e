"""Output folders you can trust: one process at a time, a manifest of the run, resumable frames.

``lock_folder`` gives a process the folder for the run's duration (a second
process gets ``RunLockedError`` and changes nothing) and tags the temporary
files written under it with the run's id. ``RunFolder`` adds what ``predict``
needs on top: a ``manifest.json`` of everything that changes a number (so
``--resume`` refuses a run made with other options or models), with the run's id
and the names of its outputs; a ``frames.jsonl`` log of finished frames keyed by
their input (a cut-off last line is dropped and that frame redone); and
``--overwrite`` that removes what the previous run's manifest lists before
anything new is written. A resumed run removes the temporary files its own
interrupted run left (named with its id) and no other file.

roadscale never deletes a file it did not write: a non-empty folder with no
manifest is not a run, and ``--overwrite`` refuses it. A run that fails before
it logs a frame leaves nothing behind: what it wrote is removed, and the folder
too when the run created it.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from ..errors import OutputError, ResumeError, RunLockedError
from .atomic import run_temp_tag, write_json, write_text
from .paths import check_output_folder, remove_stray_temp_files

__all__ = ["lock_folder", "check_not_locked", "RunFolder", "MANIFEST_NAME", "LOG_NAME", "new_run_id"]

MANIFEST_NAME = "manifest.json"
LOG_NAME = "frames.jsonl"
_FORMAT = 1


def _lock(fd: int, path: Path, option: str) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise RunLockedError(
            f"{option} {path}: another roadscale process is writing to this folder; "
            "wait for it to finish or choose another folder"
        ) from None


def check_not_locked(path: str | os.PathLike, option: str = "--out") -> None:
    """Fail early, before any model loads, when another process holds ``path``'s lock."""
    path = Path(path)
    if not path.is_dir():
        return
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        _lock(fd, path, option)
    finally:
        os.close(fd)  # closing the descriptor releases the probe's lock


def new_run_id(command: str | None = None, settings: dict | None = None) -> str:
    """A run id: 12 hex digits, in the manifest and in the run's temporary file names.

    A run of ``command`` with ``settings`` gets the digest of both, so the same run (resumed,
    or run again) has the same id and its files are byte-identical whether it was interrupted
    or not; without them, a random one.
    """
    if command is None:
        return uuid.uuid4().hex[:12]
    text = json.dumps({"command": command, "settings": settings}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@contextlib.contextmanager
def lock_folder(
    path: str | os.PathLike, option: str = "--out", run_id: str | None = None, own: Iterable[str] = ()
) -> Iterator[Path]:
    """Create ``path`` if needed and hold an exclusive lock on it until the block exits.

    The lock is the kernel's (``flock`` on the folder itself): it goes with the
    process, so a killed run never leaves a stale lock behind. Temporary files
    written under ``path`` meanwhile carry ``run_id`` (a fresh one if None); those
    an earlier, interrupted run with the same id left (in ``path`` and in its own
    output folders ``own``) are removed first, and nothing else.
    """
    path = check_output_folder(path, option)
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        _lock(fd, path, option)
        if run_id is not None:
            remove_stray_temp_files(path, run_id, own)
        with run_temp_tag(path, run_id or new_run_id()):
            yield path
    finally:
        os.close(fd)


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key} was {json.dumps(a)[:60]}, now {json.dumps(b)[:60]}")
    return out


class RunFolder:
    """The output folder of one resumable run.

    Args:
        path: the folder (created if missing).
        command: the verb that owns it ("predict").
        settings: JSON-able dict of everything that changes a number (models by
            SHA-256, road source, camera, options); ``--resume`` needs it equal.
        outputs: names (files or folders) the run writes inside ``path``;
            ``overwrite`` removes them first.
        overwrite / resume: what to do with a non-empty folder (neither: refuse).
        inputs: the run's input files; an output folder that is one of them, or holds one
            inside its outputs, is refused.
        remove_on_failure: remove what the run wrote when it fails before logging a frame (a
            run whose work is logged elsewhere, such as ``--ray``'s per-input folders, says False).

    Use as a context manager; ``finished()`` gives the logged frames, ``record``
    logs one more.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        command: str,
        settings: dict,
        outputs: Iterable[str],
        overwrite: bool = False,
        resume: bool = False,
        option: str = "--out",
        inputs: Iterable[str | os.PathLike] = (),
        remove_on_failure: bool = True,
    ):
        if overwrite and resume:
            raise OutputError("give --overwrite or --resume, not both")
        self.path = Path(path)
        self.command = command
        self.settings = json.loads(json.dumps(settings))
        self.outputs = tuple(outputs)
        self.overwrite = overwrite
        self.resume = resume
        self.option = option
        self.inputs = tuple(inputs)
        self.remove_on_failure = remove_on_failure
        self.run_id = new_run_id(command, self.settings)
        self._lock: contextlib.AbstractContextManager[Path] | None = None
        self._log: IO[str] | None = None
        self._finished: dict[str, dict] = {}
        self._created = False

    def check(self) -> None:
        """What can be checked without touching the folder (before any model loads)."""
        path = check_output_folder(self.path, self.option, self.inputs, self.outputs)
        check_not_locked(path, self.option)
        if not path.is_dir() or not any(path.iterdir()):
            return
        if not (self.overwrite or self.resume):
            raise OutputError(
                f"{self.option} {path}: folder exists and is not empty; add --overwrite to replace the "
                "previous run's outputs, or --resume to continue it"
            )
        old = self._read_manifest(path / MANIFEST_NAME)
        if old.get("command") != self.command or old.get("roadscale_run") != _FORMAT:
            raise ResumeError(
                f"{self.option} {path}: holds a '{old.get('command')}' run, not '{self.command}'; "
                "choose another folder"
            )

    def __enter__(self) -> RunFolder:
        self.check()
        self._created = not self.path.exists()
        old = self._read_manifest(self.path / MANIFEST_NAME) if self._has_content() else None
        own_id = old.get("run_id") if old is not None and self.resume else None
        if isinstance(own_id, str) and own_id.isalnum():
            self.run_id = own_id  # a resumed run is the same run: it cleans its own temporary files
        self._lock = lock_folder(self.path, self.option, self.run_id, self._own_outputs(old))
        self._lock.__enter__()
        try:
            self._prepare(old)
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        self._log = open(self.path / LOG_NAME, "a")
        return self

    def __exit__(self, *exc) -> None:
        if self._log is not None:
            self._log.close()
        try:
            if exc[0] is not None and not self._finished and self.remove_on_failure:
                self._remove_own_files()
        finally:
            assert self._lock is not None
            self._lock.__exit__(*exc)

    def _has_content(self) -> bool:
        return self.path.is_dir() and any(self.path.iterdir())

    def _own_outputs(self, manifest: dict | None) -> tuple[str, ...]:
        """The names a run's manifest says it wrote (manifests before the list: this command's)."""
        listed = manifest.get("outputs") if manifest is not None else None
        if isinstance(listed, list) and all(isinstance(n, str) for n in listed):
            names = listed
        else:
            names = list(self.outputs)
        # Only plain names inside the folder: a damaged manifest must not point elsewhere.
        return tuple(n for n in names if n and n == Path(n).name and n not in (".", ".."))

    def _remove_own_files(self) -> None:
        """After a failure before any frame was logged: the folder as it was before the run."""
        for name in (*self.outputs, LOG_NAME, MANIFEST_NAME):
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target, ignore_errors=True)
            elif target.exists() or target.is_symlink():
                target.unlink(missing_ok=True)
        if self._created:
            with contextlib.suppress(OSError):  # not empty: something else was written there
                self.path.rmdir()

    def _prepare(self, old: dict | None) -> None:
        """Resume or overwrite the run ``old`` (the folder's manifest; None: the folder is empty)."""
        manifest_path = self.path / MANIFEST_NAME
        manifest = {
            "roadscale_run": _FORMAT, "command": self.command, "run_id": self.run_id,
            "outputs": list(self.outputs), "settings": self.settings,
        }  # fmt: skip
        if self.resume and old is not None:
            changed = _differences(old.get("settings", {}), self.settings)
            if changed:
                raise ResumeError(
                    f"{self.option} {self.path}: --resume with other settings than the run there "
                    f"({'; '.join(changed[:3])}{'; ...' if len(changed) > 3 else ''}); "
                    "use the same options, or --overwrite to start again"
                )
            self._finished = self._read_log()
            if old.get("run_id") != self.run_id:  # a run of a version before run ids
                write_json(manifest_path, {**old, "run_id": self.run_id, "outputs": list(self.outputs)})
            return
        if self.overwrite and old is not None:
            old_id = old.get("run_id")
            if isinstance(old_id, str) and old_id.isalnum():
                remove_stray_temp_files(self.path, old_id, self._own_outputs(old))
            for name in (*self._own_outputs(old), LOG_NAME, MANIFEST_NAME):
                target = self.path / name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target)
                elif target.exists() or target.is_symlink():
                    target.unlink()
        write_json(manifest_path, manifest)

    def _read_manifest(self, path: Path) -> dict:
        if not path.is_file():
            held = sorted(p.name for p in self.path.iterdir())
            shown = ", ".join(held[:4]) + (f" and {len(held) - 4} more" if len(held) > 4 else "")
            raise OutputError(
                f"{self.option} {self.path}: holds {shown} but no {MANIFEST_NAME}, so it is not a roadscale "
                "run; --overwrite and --resume only replace or continue a run's own outputs: choose "
                "another folder"
            )
        damaged = f"{path}: damaged, or not a roadscale manifest; choose another folder"
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError, RecursionError):
            raise ResumeError(damaged) from None
        if not isinstance(data, dict):
            raise ResumeError(damaged)
        return data

    def annotate(self, key: str, value) -> None:
        """Add ``key`` to the manifest (what the run used, beside its settings; ``--resume`` compares
        only the settings). Deterministic values keep a resumed run's files byte-identical."""
        if key in ("roadscale_run", "command", "run_id", "outputs", "settings"):
            raise ValueError(f"{key!r} is the manifest's own")
        path = self.path / MANIFEST_NAME
        write_json(path, {**self._read_manifest(path), key: value})

    def _read_log(self) -> dict[str, dict]:
        """Finished frames by key; a cut-off or damaged line is dropped (that frame is redone)."""
        log = self.path / LOG_NAME
        entries: dict[str, dict] = {}
        good_lines = []
        if log.is_file():
            for line in log.read_text(errors="replace").splitlines():
                try:
                    entry = json.loads(line)
                except ValueError:
                    continue
                if isinstance(entry, dict) and isinstance(entry.get("key"), str):
                    entries[entry["key"]] = entry
                    good_lines.append(line)
            # Rewrite without the dropped lines, so that new lines never join a cut-off one.
            write_text(log, "".join(f"{line}\n" for line in good_lines))
        return entries

    def finished(self) -> dict[str, dict]:
        """Logged frames, key -> entry (the last entry of a key wins)."""
        return dict(self._finished)

    def entry(self, key: str) -> dict:
        """The logged entry of one frame (KeyError if it is not logged)."""
        return self._finished[key]

    def compact(self, keys: list[str]) -> None:
        """Rewrite the log as one line per key, in this order (the run's inputs), atomically."""
        assert self._log is not None
        self._log.close()
        lines = [json.dumps(self._finished[k], allow_nan=False) for k in keys if k in self._finished]
        write_text(self.path / LOG_NAME, "".join(f"{line}\n" for line in lines))
        self._finished = {k: self._finished[k] for k in keys if k in self._finished}
        self._log = open(self.path / LOG_NAME, "a")

    def record(self, key: str, entry: dict) -> None:
        """Log a finished frame (after its files are written)."""
        entry = {"key": key, **entry}
        assert self._log is not None, "record() is for an open RunFolder (a with block)"
        self._log.write(json.dumps(entry, allow_nan=False) + "\n")
        self._log.flush()
        self._finished[key] = entry
