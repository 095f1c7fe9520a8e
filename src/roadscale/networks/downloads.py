"""``--depth-model`` as a checkpoint folder or the name of an official release (downloaded once).

Monodepth2's releases (``weights.DEPTH_RELEASES``: mono_640x192, stereo_640x192, ...,
mono+stereo_1024x320) are zips of ``encoder.pth`` and ``depth.pth`` (and the pose
network's files). ``resolve_depth_model`` fetches one into
``$ROADSCALE_CACHE/depth/NAME/`` (the zip checked against the MD5 Monodepth2's own
downloader pins, unpacked into a temporary folder renamed into place), prints the
licence when it downloads, and returns the folder. ``shipped`` names the network inside the
package (``roadscale.pretrained``: trained here on the synthetic world, for trying things out).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from ..errors import InputError
from ..pretrained import shipped_model_folder
from .weights import DEPTH_RELEASES, KnownWeights, cache_dir, fetch_weights

__all__ = ["resolve_depth_model", "depth_model_identity", "CHECKPOINT_FILES", "SHIPPED"]

CHECKPOINT_FILES = ("encoder.pth", "depth.pth", "pose_encoder.pth", "pose.pth")
#: ``--depth-model shipped``: the package's own network (no download).
SHIPPED = "shipped"


def depth_model_identity(spec: str) -> str | None:
    """``name@digest`` of an official release named by ``spec``, or None for a folder."""
    known = DEPTH_RELEASES.get(spec)
    if known is None or Path(spec).is_dir():
        return None
    return f"{spec}@{known.sha256 or known.md5}"


def resolve_depth_model(
    spec: str,
    option: str = "--depth-model",
    fetch: bool = True,
    cache: str | os.PathLike | None = None,
    url: str | None = None,
    known: KnownWeights | None = None,
    say=None,
) -> Path | None:
    """The checkpoint folder ``spec`` names: a folder as is, or a release's cached folder.

    With ``fetch`` False, a release not cached yet gives None (nothing is downloaded):
    commands check their options before any download. ``url`` / ``known`` override the
    release's address and digest (mirrors, and tests with ``file://`` URLs).
    """
    path = Path(spec)
    if path.is_dir():
        return path
    if spec == SHIPPED and known is None:
        return shipped_model_folder()
    if known is None:
        known = DEPTH_RELEASES.get(spec)
    if known is None:
        raise InputError(
            f"{option} {spec}: no such checkpoint folder, and not an official release "
            f"(known: {', '.join(DEPTH_RELEASES)}; or {SHIPPED}, the package's own)"
        )
    root = (Path(cache) if cache is not None else cache_dir()) / "depth"
    folder = root / spec
    if (folder / "encoder.pth").is_file() and (folder / "depth.pth").is_file():
        return folder
    if not fetch:
        return None
    archive = fetch_weights(spec, url=url, cache=root, known=known, say=say)
    _unpack(archive, folder)
    return folder


def _unpack(archive: Path, folder: Path) -> None:
    """The checkpoint files of ``archive`` (at any depth in it) into ``folder``, atomically."""
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".tmp"))
    try:
        try:
            with zipfile.ZipFile(archive) as zf:
                for member in zf.infolist():
                    name = Path(member.filename).name  # never a path from the archive
                    if name in CHECKPOINT_FILES and not member.is_dir():
                        with zf.open(member) as src, open(tmp / name, "wb") as dst:
                            shutil.copyfileobj(src, dst)
        except zipfile.BadZipFile:
            raise InputError(f"{archive}: not a zip archive; remove it and download again") from None
        missing = [n for n in ("encoder.pth", "depth.pth") if not (tmp / n).is_file()]
        if missing:
            raise InputError(f"{archive}: the archive has no {', '.join(missing)}")
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
