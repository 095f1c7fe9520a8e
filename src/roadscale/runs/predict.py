"""``roadscale predict`` as a library: images -> per-frame metric depth files and a table, resumable.

Output layout of a run folder (README, "Command line"):

    manifest.json        what the run was made with (models by SHA-256, road source, camera, options)
    frames.jsonl         one line per finished frame, keyed by the input's absolute path and SHA-256
    depth/NAME.npy       float32 metres (only for calibrated frames)
    depth/NAME.png       KITTI 16-bit, metres x 256
    vis/NAME.png         colour-mapped inverse depth
    road/NAME.png        the road mask used
    calibration.csv/.json  one row per input, in input order
"""

from __future__ import annotations

import csv
import glob
import io
import os
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import colorize, read_rgb, save_npy, write_depth_png16, write_json, write_png, write_text
from ..io.images import probe_image
from ..io.paths import file_sha256
from ..io.run_folder import RunFolder

__all__ = [
    "PredictOutputs",
    "check_images",
    "discover_images",
    "frame_names",
    "run_predict",
    "ROW_FIELDS",
    "IMAGE_EXTS",
]

IMAGE_EXTS = (".png", ".jpg", ".jpeg")
ROW_FIELDS = (
    "frame", "image", "ok", "reason", "scale", "scale_low", "scale_high", "pitch_deg", "roll_deg",
    "num_points", "inlier_ratio", "normal_x", "normal_y", "normal_z", "offset",
)  # fmt: skip
#: The columns ``--temporal`` adds (the sequence-level scale, ``roadscale.temporal``).
FUSED_FIELDS = ("fused_scale", "fused_scale_low", "fused_scale_high", "fused_flag")
#: What a predict run writes in its folder (``--overwrite`` removes these first).
PREDICT_OUTPUTS = ("depth", "vis", "road", "calibration.csv", "calibration.json")


def discover_images(inputs: list[str], cam: int = 2) -> tuple[list[Path], Path | None]:
    """Image files of the inputs (files, folders, globs, KITTI drive folders), each once, in order.

    Returns the images and a KITTI ``calib_cam_to_cam.txt`` found beside a drive folder (or None).
    """
    images: list[Path] = []
    calib = None
    for item in inputs:
        path = Path(item)
        if any(c in item for c in "*?["):
            matches = sorted(Path(p) for p in glob.glob(item) if p.lower().endswith(IMAGE_EXTS))
            if not matches:
                raise InputError(f"{item}: the pattern matches no image")
            images += matches
        elif path.is_dir():
            data = path / f"image_0{cam}" / "data"
            folder = data if data.is_dir() else path
            if data.is_dir() and (path.parent / "calib_cam_to_cam.txt").is_file():
                calib = path.parent / "calib_cam_to_cam.txt"
            found = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTS)
            if not found:
                raise InputError(f"{path}: no images (.png/.jpg) in this folder")
            images += found
        elif path.is_file():
            images.append(path)
        else:
            raise InputError(f"{item}: no such image, folder or pattern")
    unique: dict[str, Path] = {}
    for image in images:
        unique.setdefault(os.path.realpath(image), image)  # the same file given twice is one frame
    return list(unique.values()), calib


def check_images(images: list[Path]) -> None:
    """Read every image's header: a bad file fails the run before anything is written."""
    for image in images:
        probe_image(image)


def frame_names(images: list[Path]) -> list[str]:
    """Output names: the file stems, qualified by their folders where two stems collide."""
    stems = [p.stem for p in images]
    if len(set(stems)) == len(stems):
        return stems
    names = [f"{p.parent.parent.parent.name}_{p.parent.parent.name}_{p.stem}" if p.parent.name == "data"
             else f"{p.parent.name}_{p.stem}" for p in images]  # fmt: skip
    if len(set(names)) != len(names):
        names = [f"{k:06d}_{p.stem}" for k, p in enumerate(images)]
    return names


@dataclass
class PredictOutputs:
    """What ``run_predict`` did: one row per input (input order), and how many frames it computed."""

    rows: list[dict]
    computed: int
    reused: int


def _frame_row(name: str, image_path: Path, result) -> dict:
    row = {"frame": name, "image": str(image_path), **result.calibration.as_row()}
    row.pop("method")
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}


def _write_frame(out: Path, name: str, result) -> None:
    depth_npy, depth_png = out / "depth" / f"{name}.npy", out / "depth" / f"{name}.png"
    if result.metric_depth is not None:
        save_npy(depth_npy, result.metric_depth.astype(np.float32))
        write_depth_png16(depth_png, result.metric_depth)
    else:  # a frame redone without a scale must not keep an earlier run's depth
        depth_npy.unlink(missing_ok=True)
        depth_png.unlink(missing_ok=True)
    write_png(out / "vis" / f"{name}.png", colorize(result.disparity))
    write_png(out / "road" / f"{name}.png", result.road_mask)


def add_fused_scales(rows: list[dict], images: list[Path], mode: str) -> list[dict]:
    """The rows with the sequence-level scale of each frame (``FUSED_FIELDS``).

    A sequence is the inputs of one folder, in input order; ``mode`` "online" (causal,
    ``temporal.ScaleTracker``) or "offline" (``temporal.smooth_scales``).
    """
    from ..temporal import fuse_groups

    out = [dict(r) for r in rows]
    for row, f in zip(out, fuse_groups(rows, [str(p.parent) for p in images], mode), strict=True):
        values = zip(FUSED_FIELDS[:3], (f.scale, f.scale_low, f.scale_high), strict=True)
        row.update({k: (v if np.isfinite(v) else None) for k, v in values}, fused_flag=f.flag)
    return out


def write_tables(out: Path, rows: list[dict]) -> None:
    """``calibration.csv`` (quoted where needed) and ``calibration.json``."""
    fields = ROW_FIELDS + (FUSED_FIELDS if rows and "fused_flag" in rows[0] else ())
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row.get(k) for k in fields})
    write_text(out / "calibration.csv", buffer.getvalue())
    write_json(out / "calibration.json", rows)


def image_key(path: Path) -> tuple[str, str]:
    """(absolute path, content SHA-256) of an input: a frame is reused only for the same file and content."""
    return os.path.abspath(path), file_sha256(path)


def run_predict(
    images: list[Path],
    run: RunFolder,
    pipeline_for: Callable[[tuple[int, int]], object],
    batch_size: int = 4,
    progress: Callable | None = None,
    temporal: str = "none",
) -> PredictOutputs:
    """Run every image through its pipeline into ``run``'s folder, reusing the frames already logged.

    Args:
        images: input image files (unique).
        run: the open ``RunFolder``.
        pipeline_for: ``pipeline_for((H, W))`` gives the ``MetricDepthPipeline`` for that image size.
        batch_size: images per network call (same-size images are batched together).
        progress: ``progress(total, initial)`` -> a context manager with ``update(n)`` (e.g. tqdm).
        temporal: "none", or "online"/"offline" to add each frame's sequence-level scale.
    """
    check_images(images)
    names = frame_names(images)
    keys = [image_key(p) for p in images]
    key_text = [f"{path}|{sha}" for path, sha in keys]
    # Reuse a logged frame only if its files are still its own: the last frame logged under a name
    # owns that name's files.
    owner: dict[str, str] = {}
    for key, entry in run.finished().items():
        owner[entry["name"]] = key
    done: dict[int, dict] = {}
    for i, (name, key) in enumerate(zip(names, key_text, strict=True)):
        if owner.get(name) == key:
            done[i] = run.finished()[key]["row"] | {"frame": name, "image": str(images[i])}
    # Batches are fixed slices of the input list, and a batch is computed whole or not at all:
    # the network's output depends on a batch's make-up in the last bit, so a resumed run
    # recomputes an interrupted batch entirely and its files match an uninterrupted run's.
    batches = [range(k, min(k + batch_size, len(images))) for k in range(0, len(images), batch_size)]
    todo = [b for b in batches if not all(i in done for i in b)]
    computed = sum(len(b) for b in todo)
    out = run.path
    bar = progress(len(images), len(images) - computed) if progress else None
    with bar if bar is not None else _NullBar() as bar:
        for batch in todo:
            by_size: dict[tuple[int, int], list[tuple[int, np.ndarray]]] = defaultdict(list)
            for i in batch:
                rgb = read_rgb(images[i])
                by_size[rgb.shape[:2]].append((i, rgb))
            for size, items in by_size.items():
                results = pipeline_for(size).run([rgb for _, rgb in items])
                for (i, _), result in zip(items, results, strict=True):
                    _write_frame(out, names[i], result)
                    row = _frame_row(names[i], images[i], result)
                    run.record(key_text[i], {"name": names[i], "input": keys[i][0], "sha256": keys[i][1],
                                             "row": row})  # fmt: skip
                    done[i] = row
                    bar.update(1)
    rows = [done[i] for i in range(len(images))]
    run.compact(key_text)  # the log of a finished run is the same whatever interrupted it
    if temporal != "none":
        rows = add_fused_scales(rows, images, temporal)
    write_tables(out, rows)
    return PredictOutputs(rows=rows, computed=computed, reused=len(images) - computed)


class _NullBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int) -> None:
        pass
