"""`roadscale predict`: images -> metric depth, road mask, scale, pitch and roll, per frame."""

from __future__ import annotations

import glob
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import typer
from tqdm import tqdm

from ..io import (
    colorize,
    read_rgb,
    save_npy,
    write_depth_png16,
    write_json,
    write_png,
    write_text,
)
from .common import UserError, check_height, console, parse_intrinsics, reports_errors

IMAGE_EXTS = (".png", ".jpg", ".jpeg")
ROW_FIELDS = (
    "frame", "image", "ok", "reason", "scale", "pitch_deg", "roll_deg", "num_points", "inlier_ratio",
    "normal_x", "normal_y", "normal_z", "offset",
)  # fmt: skip


def _images_of(inputs: list[str], cam: int) -> tuple[list[Path], Path | None]:
    """Image files of the inputs, and a KITTI calibration found beside a drive folder."""
    images: list[Path] = []
    calib = None
    for item in inputs:
        path = Path(item)
        if any(c in item for c in "*?["):
            matches = sorted(Path(p) for p in glob.glob(item) if p.lower().endswith(IMAGE_EXTS))
            if not matches:
                raise UserError(f"{item}: the pattern matches no image")
            images += matches
        elif path.is_dir():
            data = path / f"image_0{cam}" / "data"
            folder = data if data.is_dir() else path
            if data.is_dir() and (path.parent / "calib_cam_to_cam.txt").is_file():
                calib = path.parent / "calib_cam_to_cam.txt"
            found = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTS)
            if not found:
                raise UserError(f"{path}: no images (.png/.jpg) in this folder")
            images += found
        elif path.is_file():
            images.append(path)
        else:
            raise UserError(f"{item}: no such image, folder or pattern")
    return images, calib


def _check_images(images: list[Path]) -> None:
    """Open every image's header before any output is written: a bad file fails the run up front."""
    from PIL import Image, UnidentifiedImageError

    for path in images:
        try:
            with Image.open(path) as im:
                im.size  # noqa: B018 - reading the header is the check
        except (UnidentifiedImageError, OSError):
            raise UserError(f"{path}: not a readable image") from None


def _names(images: list[Path]) -> list[str]:
    stems = [p.stem for p in images]
    if len(set(stems)) == len(stems):
        return stems
    return [f"{p.parent.parent.parent.name}_{p.parent.parent.name}_{p.stem}" if p.parent.name == "data"
            else f"{p.parent.name}_{p.stem}" for p in images]  # fmt: skip


def _check_output(out: Path, overwrite: bool, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (overwrite or resume):
        raise UserError(f"{out}: folder exists and is not empty; add --overwrite, or --resume to continue it")


def _device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available here")
    if name not in ("cpu", "cuda"):
        raise UserError(f"--device must be auto, cpu or cuda, got {name!r}")
    return name


def _road_source(spec: str, camera_height: float, device: str):
    if spec == "ground":
        from ..ground import GroundDetector

        return GroundDetector(camera_height=camera_height)
    from ..networks.segmentation import load_road_model

    return load_road_model(spec, device=device)


def _write_frame(out: Path, name: str, image_path: Path, result) -> dict:
    cal = result.calibration
    row = {"frame": name, "image": str(image_path), **cal.as_row()}
    row.pop("method")
    if result.metric_depth is not None:
        save_npy(out / "depth" / f"{name}.npy", result.metric_depth.astype(np.float32))
        write_depth_png16(out / "depth" / f"{name}.png", result.metric_depth)
    write_png(out / "vis" / f"{name}.png", colorize(result.disparity))
    write_png(out / "road" / f"{name}.png", result.road_mask)
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}


@reports_errors
def predict(
    inputs: list[str] = typer.Argument(..., help="Images, folders, glob patterns or KITTI drive folders."),
    depth_model: Path = typer.Option(
        ..., help="Monodepth2-style checkpoint folder (encoder.pth, depth.pth)."
    ),
    arch: str = typer.Option(None, help="Insist on an architecture (default: read from the checkpoint)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    road_source: str = typer.Option(
        "ground", help="'ground' (no network) or a road model KIND:PATH[@HxW], e.g. espnetv2:weights.pth."
    ),
    calib: Path = typer.Option(
        None, help="KITTI calibration file (calib_cam_to_cam.txt or calib/000000.txt)."
    ),
    cam: int = typer.Option(2, help="KITTI camera index in --calib (2 = left colour)."),
    intrinsics: str = typer.Option(None, help="fx,fy,cx,cy in pixels of the original images."),
    camera_height: float = typer.Option(1.65, help="Camera height above the road, metres."),
    batch_size: int = typer.Option(4, help="Images per network call."),
    device: str = typer.Option("auto", help="auto, cpu or cuda."),
    overwrite: bool = typer.Option(False, help="Write into a non-empty output folder."),
    resume: bool = typer.Option(False, help="Continue an interrupted run: skip the frames already done."),
):
    """Metric depth for your images: depth network, road source, calibration, per-frame outputs."""
    check_height(camera_height)
    if batch_size < 1:
        raise UserError(f"--batch-size must be >= 1, got {batch_size}")
    images, drive_calib = _images_of(inputs, cam)
    _check_images(images)
    names = _names(images)
    _check_output(out, overwrite, resume)
    if intrinsics is not None and calib is not None:
        raise UserError("give --calib or --intrinsics, not both")
    K_image, K_size = None, None
    if intrinsics is not None:
        K_image = parse_intrinsics(intrinsics)
    else:
        from ..kitti.camera import read_camera_intrinsics

        source = calib or drive_calib
        if source is None:
            raise UserError("give the camera: --calib FILE or --intrinsics fx,fy,cx,cy")
        K_image, K_size = read_camera_intrinsics(source, cam)

    dev = _device(device)
    from ..networks import load_depth_model
    from ..pipeline import MetricDepthPipeline

    model = load_depth_model(depth_model, arch=arch, device=dev)
    road = _road_source(road_source, camera_height, dev)
    out.mkdir(parents=True, exist_ok=True)
    progress_file = out / "frames.jsonl"
    done: dict[str, dict] = {}
    if resume and progress_file.is_file():
        for line in progress_file.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["frame"]] = row
    elif progress_file.exists():
        progress_file.unlink()

    todo = [(n, p) for n, p in zip(names, images, strict=True) if n not in done]
    pipelines: dict[tuple[int, int], MetricDepthPipeline] = {}
    bar = tqdm(total=len(names), initial=len(names) - len(todo), desc="predict", unit="frame")
    with open(progress_file, "a") as log, bar:
        by_size = defaultdict(list)
        for start in range(0, len(todo), batch_size):
            batch = todo[start : start + batch_size]
            loaded = [(n, p, read_rgb(p)) for n, p in batch]
            by_size.clear()
            for item in loaded:
                by_size[item[2].shape[:2]].append(item)
            for size, items in by_size.items():
                if size not in pipelines:
                    if K_size is not None and K_size != size:
                        K = K_image.copy()  # the calibration is for K_size: rescale to this image size
                        from ..geometry import rescale_intrinsics

                        K = rescale_intrinsics(K, K_size, size)
                    else:
                        K = K_image
                    pipelines[size] = MetricDepthPipeline(model, road, K, size, camera_height)
                results = pipelines[size].run([im for _, _, im in items])
                for (name, path, _), result in zip(items, results, strict=True):
                    row = _write_frame(out, name, path, result)
                    log.write(json.dumps(row) + "\n")
                    log.flush()
                    done[name] = row
                    bar.update(1)
    rows = [done[n] for n in names]
    _write_tables(out, rows)
    failed = [r for r in rows if not r["ok"]]
    console.print(
        f"{len(rows)} frames: {len(rows) - len(failed)} calibrated, {len(failed)} without a scale"
        + (f" ({', '.join(sorted({r['reason'] for r in failed}))})" if failed else "")
        + f"; outputs in {out}"
    )


def _write_tables(out: Path, rows: list[dict]) -> None:
    fields = list(ROW_FIELDS)
    lines = [",".join(fields)]
    for r in rows:
        lines.append(",".join("" if r.get(f) is None else str(r.get(f)) for f in fields))
    write_text(out / "calibration.csv", "\n".join(lines) + "\n")
    write_json(out / "calibration.json", rows)


__all__ = ["predict"]
