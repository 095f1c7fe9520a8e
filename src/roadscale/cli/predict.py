"""`roadscale predict`: images and videos -> metric depth, road mask, scale, pitch and roll, per frame."""

from __future__ import annotations

import os
from pathlib import Path

import typer
from tqdm import tqdm

from ..camera import FRAMINGS
from ..io.paths import check_output_file
from ..nominal import CAMERA_HEIGHT_RANGE, MOUNTING_LIMIT_DEG, NOMINAL_CAMERA_HEIGHT
from ..road_spec import parse_road_spec
from ..runs.inputs import VideoSelection, check_inputs, discover_inputs
from ..runs.job import PredictJob, run_job
from ..runs.predict import FRAME_FILES, OUTPUT_GRIDS, POINTCLOUD_MAX_DEPTH, TEMPORAL_CHOICES, PredictOptions
from ..runs.stack import DEFAULT_CALIBRATION, StackSpec, check_framing_backend
from ..validation import check_choice
from .common import (
    UserError,
    calibration_option,
    check_calibration,
    check_range,
    check_video_span,
    console,
    parse_intrinsics,
    reports_errors,
)

DEVICES = ("auto", "cpu", "cuda")


@reports_errors
def predict(
    inputs: list[str] = typer.Argument(
        ..., help="Images, folders, glob patterns, KITTI drive folders or videos (.mp4, .mov, .mkv, ...)."
    ),
    depth_model: str = typer.Option(
        ...,
        help="Monodepth2-style checkpoint folder (encoder.pth, depth.pth), or the name of an official "
        "Monodepth2 release (e.g. mono_640x192: downloaded once, hash-checked, cached), or shipped "
        "(the package's own network, trained on the synthetic world: for trying things out).",
    ),
    arch: str = typer.Option(None, help="Insist on an architecture (default: read from the checkpoint)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    road_source: str = typer.Option(
        "ground",
        help="'ground' (no network), a road model KIND:PATH[@HxW] (e.g. espnetv2:weights.pth), or "
        "espnetv2 / espnet / adas alone: their public weights, downloaded once, hash-checked, cached.",
    ),
    camera: Path = typer.Option(
        None,
        help="Camera file: roadscale YAML, OpenCV calibration YAML/XML, ROS camera_info YAML or KITTI "
        "calibration. A camera.yaml beside an input (or drive.yaml beside drive.mp4) is that input's own.",
    ),
    calib: Path = typer.Option(
        None, help="KITTI calibration file (calib_cam_to_cam.txt or calib/000000.txt)."
    ),
    cam: int = typer.Option(2, help="KITTI camera index in --calib (2 = left colour)."),
    intrinsics: str = typer.Option(None, help="fx,fy,cx,cy in pixels of the images as they are."),
    camera_height: float = typer.Option(
        None,
        help=f"Camera height above the road, metres (default: the camera file's, else "
        f"{NOMINAL_CAMERA_HEIGHT}).",
    ),
    pitch: float = typer.Option(
        None, help="Mounting pitch, degrees, > 0 looks down (default: the file's, else 0)."
    ),
    roll: float = typer.Option(
        None, help="Mounting roll, degrees, > 0 right side lower (default: the file's, else 0)."
    ),
    bonnet_row: int = typer.Option(
        None,
        help="First image row (from the top) that shows your own car's bonnet or dashboard: the rows "
        "from it down are never road and get no depth (default: the camera file's, else none).",
    ),
    framing: str = typer.Option(
        "auto",
        help="How an image meets the network's grid: 'focal' (resized to the network's training "
        "focal length, then cropped or padded: a narrow lens shown smaller), 'crop' (the network's "
        "aspect, horizon placed as in training), 'pad', 'squash' (the whole image resized), 'fit' (the "
        "whole image at the training focal length on a grid of its own, multiples of 32; torch "
        "backend); 'auto': focal for networks 320 or more pixels wide, crop for smaller ones.",
    ),
    calibration: str = calibration_option(DEFAULT_CALIBRATION),
    output_grid: str = typer.Option(
        "input", help="Metric depth at the 'input' image's resolution, or on the 'network' grid."
    ),
    every: int = typer.Option(1, help="Videos and bags: keep every Nth frame."),
    start: float = typer.Option(0.0, help="Videos and bags: first second to process (from the first frame)."),
    end: float = typer.Option(None, help="Videos and bags: stop at this second (default: the end)."),
    topic: str = typer.Option(
        None, help="ROS bags: the image topic (sensor_msgs Image or CompressedImage; default: the only one)."
    ),
    camera_info_topic: str = typer.Option(
        None,
        help="ROS bags: the sensor_msgs CameraInfo topic that is the camera (default: the image topic's "
        "camera_info; --camera, --calib or --intrinsics instead of it).",
    ),
    video_out: Path = typer.Option(
        None, help="Write a colourised metric-depth MP4 (scale, pitch, roll, a metres colour bar)."
    ),
    mcap_out: Path = typer.Option(
        None,
        help="Write the metric depth as a ROS 2 MCAP file beside the drive: sensor_msgs/Image 32FC1, its "
        "CameraInfo and the calibration as JSON, with the frames' stamps (docs/robotics.md; the ros extra).",
    ),
    rerun: str = typer.Option(
        None,
        help="Write a Rerun recording (.rrd: image, metric depth, road, points, road plane, scale, pitch "
        "and roll on the frames' timeline), or 'spawn' to show it in a Rerun viewer (the rerun extra).",
    ),
    pointcloud: bool = typer.Option(False, help="Write a coloured metric PLY point cloud per frame."),
    pointcloud_every: int = typer.Option(1, help="With --pointcloud: only every Nth frame."),
    outputs: str = typer.Option(
        ",".join(FRAME_FILES),
        help="Per-frame files to write, comma-separated: depth (.npy), png (16-bit depth), vis, road; "
        "'none' for the tables only (with --video-out or --pointcloud, no per-frame picture work).",
    ),
    pointcloud_max_depth: float = typer.Option(
        POINTCLOUD_MAX_DEPTH, help="With --pointcloud: leave out points farther than this, metres (the sky)."
    ),
    batch_size: int = typer.Option(4, help="Frames per network call (at least --road-every)."),
    road_every: int = typer.Option(
        1,
        help="Run the road source on every Nth frame of a sequence (a video, a bag, a folder's images); "
        "the frames between reuse its mask, each calibrated on its own depth. The batch grows to N "
        "frames where it is smaller (docs/networks.md: speed and the scale's cost).",
    ),
    device: str = typer.Option("auto", help="auto, cpu or cuda."),
    backend: str = typer.Option(
        "auto",
        help="Inference runtime: torch, onnx (ONNX Runtime), openvino; auto: torch on a GPU, on CPU the "
        "fastest installed (OpenVINO, then ONNX Runtime, then torch). Said in the run's log.",
    ),
    overwrite: bool = typer.Option(False, help="Replace the previous run's outputs in a non-empty folder."),
    resume: bool = typer.Option(
        False, help="Continue an interrupted run (same options and models; changed inputs are redone)."
    ),
    ray: str = typer.Option(
        None,
        help="Spread the inputs over Ray: 'local' (a Ray on this machine) or a cluster's ADDRESS; one "
        "task per video or folder, each a resumable run in OUT/inputs/NAME, the merged table in OUT.",
    ),
    ray_workers: int = typer.Option(None, help="With --ray local: CPUs for Ray (default: all)."),
    interval_floor: float = typer.Option(
        None,
        help="The scale intervals' floor, a log-scale standard deviation (default: the depth network's "
        "measured one, else 0.056; measure yours with scripts/interval_floor.py).",
    ),
    temporal: str = typer.Option(
        "none",
        help="Add a sequence-level scale per frame (fused_* columns): 'online' (causal) or 'offline' "
        "(the whole sequence); frames without road get one too. A sequence is one folder's images "
        "or one video.",
    ),
):
    """Metric depth for your images and videos: depth network, road source, calibration, per frame."""
    check_range("--camera-height", camera_height, *CAMERA_HEIGHT_RANGE, allow_none=True)
    check_range("--pitch", pitch, -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, allow_none=True)
    check_range("--roll", roll, -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, allow_none=True)
    check_range("--bonnet-row", bonnet_row, 1, 100_000, allow_none=True)
    check_range("--batch-size", batch_size, 1, 1024)
    check_range("--cam", cam, 0, 3)
    check_range("--every", every, 1, 1_000_000)
    check_range("--road-every", road_every, 1, 1000)
    check_range("--pointcloud-every", pointcloud_every, 1, 1_000_000)
    check_range("--pointcloud-max-depth", pointcloud_max_depth, 0, 100_000, low_open=True)
    frame_files = _frame_files(outputs)
    check_video_span(start, end)
    check_range("--ray-workers", ray_workers, 1, 4096, allow_none=True)
    check_range("--interval-floor", interval_floor, 0, 1, allow_none=True)
    check_choice("--device", device, DEVICES)
    check_choice("--temporal", temporal, TEMPORAL_CHOICES)
    check_choice("--framing", framing, FRAMINGS)
    check_framing_backend(framing, backend)
    check_calibration(calibration)
    check_choice("--output-grid", output_grid, OUTPUT_GRIDS)
    parse_road_spec(road_source, "--road-source", allow=("ground",))
    if sum(x is not None for x in (camera, calib, intrinsics)) > 1:
        raise UserError("give one of --camera, --calib and --intrinsics")
    for option, path in (("--camera", camera), ("--calib", calib)):
        if path is not None and not path.is_file():
            raise UserError(f"{option} {path}: no such file")
    from ..networks.downloads import resolve_depth_model

    resolve_depth_model(depth_model, "--depth-model", fetch=False)  # a path or a known release
    files, drive_calib = discover_inputs(inputs, cam)
    sizes = check_inputs(files, end, start, topic, camera_info_topic)
    frame_files = _check_run_files(files, ray, video_out, mcap_out, rerun, frame_files)
    stack = StackSpec(depth_model, road_source, arch, framing, device, backend, interval_floor, calibration)
    job = PredictJob(
        stack=stack,
        **_camera_options(camera, calib or drive_calib, cam, intrinsics),
        overrides={
            "camera_height": camera_height,
            "pitch_deg": pitch,
            "roll_deg": roll,
            "bonnet_row": bonnet_row,
        },
        options=PredictOptions(
            output_grid,
            pointcloud_every if pointcloud else 0,
            video_out is not None,
            max(batch_size, road_every),
            temporal,
            pointcloud_max_depth=pointcloud_max_depth,
            files=frame_files,
            road_every=road_every,
        ),  # fmt: skip
        selection=VideoSelection(every, start, end, topic, camera_info_topic),
    )
    chooser = job.chooser()
    for f in files:  # every camera checked before anything is written
        chooser(f.path, sizes[f.path])
    say = lambda text: console.print(text, markup=False, highlight=False)  # noqa: E731

    def progress(total):
        return tqdm(total=total, desc="predict", unit="frame", disable=None)

    if ray is not None:
        from ..runs.distributed import run_on_ray

        if resume and overwrite:
            raise UserError("give --overwrite or --resume, not both")
        result = run_on_ray(job, files, out, ray, resume=resume, overwrite=overwrite, workers=ray_workers,
                            say=say)  # fmt: skip
    else:
        result = run_job(job, files, out, resume=resume, overwrite=overwrite, sizes=sizes,
                         video_out=video_out, mcap_out=mcap_out, rerun=rerun, progress=progress,
                         say=say)  # fmt: skip
    say(_summary_line(result, out, video_out))
    for group, row in result.static_bands.items():
        say(
            f"warning: {group}: the rows from {row} down hardly change from frame to frame while the road "
            f"above them does: your own car's bonnet or dashboard? If so, run again with --bonnet-row {row} "
            f"(or bonnet_row: {row} in its camera file): without it the bonnet may be taken for road "
            "(README, 'Your own camera')"
        )


def _frame_files(text: str) -> tuple[str, ...]:
    """``--outputs``: the per-frame files, in ``FRAME_FILES`` order ('none': no file)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if names == ["none"]:
        return ()
    unknown = [name for name in names if name not in FRAME_FILES]
    if unknown or not names:
        raise UserError(
            f"--outputs must be 'none' or names from {', '.join(FRAME_FILES)} joined by commas, got {text!r}"
        )
    return tuple(kind for kind in FRAME_FILES if kind in names)


def _camera_options(camera: Path | None, kitti: Path | None, cam: int, intrinsics: str | None) -> dict:
    """PredictJob's camera fields: a camera file, else intrinsics, else a KITTI calibration (the
    drive's own, beside its folder), else none (every input's own camera file)."""
    if camera is not None:
        return {"camera_file": str(camera)}
    if intrinsics is not None:
        K = parse_intrinsics(intrinsics)
        return {"intrinsics": tuple(float(v) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))}
    return {"kitti_calib": (str(kitti), cam)} if kitti is not None else {}


def _summary_line(result, out: Path, video_out: Path | None) -> str:
    rows = result.rows
    failed = [r for r in rows if not r["ok"]]
    reasons = f" ({', '.join(sorted({r['reason'] for r in failed}))})" if failed else ""
    reused = f"; {result.reused} reused from the earlier run" if result.reused else ""
    video = f"; video {os.fspath(video_out)}" if video_out is not None else ""
    return (
        f"{len(rows)} frames: {len(rows) - len(failed)} calibrated, {len(failed)} without a scale{reasons}"
        f"{reused}; outputs in {os.fspath(out)}{video}"
    )


def _check_run_files(files, ray, video_out, mcap_out, rerun, frame_files) -> tuple[str, ...]:
    """The one-file outputs of a run (--video-out, --mcap-out, --rerun) checked before any model
    loads; the per-frame files they need added to ``frame_files``."""
    from ..errors import require_packages

    inputs = [f.path for f in files]
    for option, value, suffix in (("--video-out", video_out, ".mp4"), ("--mcap-out", mcap_out, ".mcap"),
                                  ("--rerun", rerun, ".rrd")):  # fmt: skip
        if value is None:
            continue
        if ray is not None:
            raise UserError(f"{option} writes one file of one run: not with --ray")
        if option == "--rerun":
            require_packages("--rerun", ("rerun",), "rerun")
            from ..io.rrd import SPAWN

            if value == SPAWN:
                continue
        if option == "--mcap-out":
            require_packages("--mcap-out", ("rosbags",), "ros")
        check_output_file(Path(value), option, inputs=inputs, suffixes=(suffix,))
    if mcap_out is not None and "depth" not in frame_files:  # the MCAP is made from the depth files
        frame_files = tuple(kind for kind in ("depth", *frame_files) if kind in FRAME_FILES)
    return frame_files


__all__ = ["predict"]
