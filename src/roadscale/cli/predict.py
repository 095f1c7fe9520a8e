"""`roadscale predict`: images -> metric depth, road mask, scale, pitch and roll, per frame."""

from __future__ import annotations

import os
from pathlib import Path

import typer
from tqdm import tqdm

from ..io.paths import files_sha256, road_spec_fingerprint
from ..io.run_folder import RunFolder
from ..road_sources import road_source_from_spec
from ..road_spec import parse_road_spec
from ..runs.predict import PREDICT_OUTPUTS, check_images, discover_images, run_predict
from ..validation import check_choice
from .common import (
    UserError,
    check_height,
    check_range,
    console,
    parse_intrinsics,
    reports_errors,
)

DEVICES = ("auto", "cpu", "cuda")


def _device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available here")
    return name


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
    overwrite: bool = typer.Option(False, help="Replace the previous run's outputs in a non-empty folder."),
    resume: bool = typer.Option(
        False, help="Continue an interrupted run (same options and models; changed images are redone)."
    ),
    temporal: str = typer.Option(
        "none",
        help="Add a sequence-level scale per frame (fused_* columns): 'online' (causal) or 'offline' "
        "(the whole sequence); frames without road get one too. A sequence is one folder's images.",
    ),
):
    """Metric depth for your images: depth network, road source, calibration, per-frame outputs."""
    check_height(camera_height)
    check_range("--batch-size", batch_size, 1, 1024)
    check_range("--cam", cam, 0, 3)
    check_choice("--device", device, DEVICES)
    check_choice("--temporal", temporal, ("none", "online", "offline"))
    parse_road_spec(road_source, "--road-source", allow=("ground",))
    if intrinsics is not None and calib is not None:
        raise UserError("give --calib or --intrinsics, not both")
    if not depth_model.is_dir():
        raise UserError(f"--depth-model {depth_model}: no such checkpoint folder")
    K_image = parse_intrinsics(intrinsics) if intrinsics is not None else None
    images, drive_calib = discover_images(inputs, cam)
    check_images(images)
    K_size = None
    if K_image is None:
        from ..kitti.camera import read_camera_intrinsics

        source = calib or drive_calib
        if source is None:
            raise UserError("give the camera: --calib FILE or --intrinsics fx,fy,cx,cy")
        K_image, K_size = read_camera_intrinsics(source, cam)
    from ..calibration import RoadCalibrator

    calibrator = RoadCalibrator(camera_height=camera_height)
    settings = {
        "calibrator": repr(calibrator),
        "depth_model": files_sha256(depth_model / n for n in ("encoder.pth", "depth.pth")),
        "arch": arch,
        "road_source": road_spec_fingerprint(road_source),
        "K_image": K_image.tolist(),
        "K_size": K_size,
        "camera_height": camera_height,
        "device": device,
    }  # --temporal is not here: it only adds columns, recomputed from the rows at the end
    run = RunFolder(out, "predict", settings, PREDICT_OUTPUTS, overwrite=overwrite, resume=resume)
    run.check()  # before any model loads

    dev = _device(device)
    from ..geometry import rescale_intrinsics
    from ..networks import load_depth_model
    from ..pipeline import MetricDepthPipeline

    model = load_depth_model(depth_model, arch=arch, device=dev)
    road = road_source_from_spec(road_source, camera_height, dev)
    pipelines: dict[tuple[int, int], MetricDepthPipeline] = {}

    def pipeline_for(size):
        if size not in pipelines:
            # A KITTI calibration is for its rectified size: rescale K to this image's size.
            K = rescale_intrinsics(K_image, K_size, size) if K_size not in (None, size) else K_image
            pipelines[size] = MetricDepthPipeline(model, road, K, size, camera_height, calibrator)
        return pipelines[size]

    def progress(total, initial):
        return tqdm(total=total, initial=initial, desc="predict", unit="frame", disable=None)

    with run:
        result = run_predict(images, run, pipeline_for, batch_size, progress, temporal)
    rows = result.rows
    failed = [r for r in rows if not r["ok"]]
    console.print(
        f"{len(rows)} frames: {len(rows) - len(failed)} calibrated, {len(failed)} without a scale"
        + (f" ({', '.join(sorted({r['reason'] for r in failed}))})" if failed else "")
        + (f"; {result.reused} reused from the earlier run" if result.reused else "")
        + f"; outputs in {os.fspath(out)}",
        markup=False,
        highlight=False,
    )


__all__ = ["predict"]
