"""`roadscale predict`: images and videos -> metric depth, road mask, scale, pitch and roll, per frame."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from ..errors import require_packages
from ..io.live import OPEN_TIMEOUT_S
from ..io.paths import check_output_file
from ..io.rrd import SPAWN
from ..road_spec import parse_road_every, parse_road_spec
from ..runs.cameras import CameraOverrides
from ..runs.distributed import run_on_ray
from ..runs.inputs import VideoSelection, check_inputs, discover_inputs
from ..runs.job import PredictJob, run_job
from ..runs.predict import FRAME_FILES, OUTPUT_GRIDS, POINTCLOUD_MAX_DEPTH, TEMPORAL_CHOICES, PredictOptions
from ..runs.stack import DEFAULT_CALIBRATION, StackSpec, check_framing_backend
from .common import (
    UserError,
    calibration_option,
    check_calibration,
    check_video_span,
    parse_intrinsics,
    reports_errors,
    say,
)
from .options import (
    Arch,
    BagTopic,
    CameraFile,
    CameraHeightOverride,
    CameraInfoTopic,
    DepthModel,
    Device,
    Framing,
    IntervalFloor,
    Intrinsics,
    KittiCalib,
    Pitch,
    RayWorkers,
    RoadSource,
    Roll,
    VideoEnd,
    VideoStart,
    in_range,
    one_of,
)
from .progress import progress_bar

# torch imported where used: the command line starts, and the numpy core runs, without loading it.


Inputs = Annotated[
    list[str],
    typer.Argument(
        help="Images, folders, glob patterns, KITTI drive folders, videos (.mp4, .mov, .mkv, ...), ROS bags, "
        "or a live stream: rtsp:// (or rtmp, http, udp, tcp, srt) URL, /dev/videoN, a named pipe."
    ),
]
Out = Annotated[Path, typer.Option("--out", "-o", help="Output folder.")]
Cam = Annotated[int, typer.Option(help="KITTI camera index in --calib (2 = left colour)."), in_range(0, 3)]
BonnetRow = Annotated[
    int,
    typer.Option(
        help="First image row (from the top) that shows your own car's bonnet or dashboard: the rows "
        "from it down are never road and get no depth (default: the camera file's, else none).",
    ),
    in_range(1, 100_000),
]
OutputGrid = Annotated[
    str,
    typer.Option(help="Metric depth at the 'input' image's resolution, or on the 'network' grid."),
    one_of(OUTPUT_GRIDS),
]
Every = Annotated[int, typer.Option(help="Videos and bags: keep every Nth frame."), in_range(1, 1_000_000)]
VideoOut = Annotated[
    Path, typer.Option(help="Write a colourised metric-depth MP4 (scale, pitch, roll, a metres colour bar).")
]
McapOut = Annotated[
    Path,
    typer.Option(
        help="Write the metric depth as a ROS 2 MCAP file beside the drive: sensor_msgs/Image 32FC1, its "
        "CameraInfo and the calibration as JSON, with the frames' stamps (docs/robotics.md; the ros extra).",
    ),
]
Rerun = Annotated[
    str,
    typer.Option(
        help="Write a Rerun recording (.rrd: image, metric depth, road, points, road plane, scale, pitch "
        "and roll on the frames' timeline), or 'spawn' to show it in a Rerun viewer (the rerun extra).",
    ),
]
Pointcloud = Annotated[bool, typer.Option(help="Write a coloured metric PLY point cloud per frame.")]
PointcloudEvery = Annotated[
    int, typer.Option(help="With --pointcloud: only every Nth frame."), in_range(1, 1_000_000)
]
Outputs = Annotated[
    str,
    typer.Option(
        help="Per-frame files to write, comma-separated: depth (.npy), png (16-bit depth), vis, road; "
        "'none' for the tables only (with --video-out or --pointcloud, no per-frame picture work).",
    ),
]
PointcloudMaxDepth = Annotated[
    float,
    typer.Option(help="With --pointcloud: leave out points farther than this, metres (the sky)."),
    in_range(0, 100_000, low_open=True),
]
BatchSize = Annotated[
    int, typer.Option(help="Frames per network call (at least --road-every)."), in_range(1, 1024)
]
RoadEvery = Annotated[
    str,
    typer.Option(
        help="Run the road source on every Nth frame of a sequence (a video, a bag, a folder's images); "
        "the frames between reuse its mask, each calibrated on its own depth. The batch grows to N "
        "frames where it is smaller. 'auto': N by the road source's cost (adas 4, ESPNetv2 8, ground 1), "
        "and a frame whose held road calibrates badly finds its own (docs/networks.md).",
    ),
]
Backend = Annotated[
    str,
    typer.Option(
        help="Inference runtime: torch, onnx (ONNX Runtime), openvino; auto: torch on a GPU, on CPU the "
        "fastest installed (OpenVINO, then ONNX Runtime, then torch). Said in the run's log.",
    ),
]
Overwrite = Annotated[bool, typer.Option(help="Replace the previous run's outputs in a non-empty folder.")]
Resume = Annotated[
    bool,
    typer.Option(help="Continue an interrupted run (same options and models; changed inputs are redone)."),
]
Ray = Annotated[
    str,
    typer.Option(
        help="Spread the inputs over Ray: 'local' (a Ray on this machine) or a cluster's ADDRESS; one "
        "task per video or folder, each a resumable run in OUT/inputs/NAME, the merged table in OUT.",
    ),
]
StreamTimeout = Annotated[
    float,
    typer.Option(help="A live stream: seconds to wait for it to open, and for each frame after."),
    in_range(0, 3600, low_open=True),
]
Temporal = Annotated[
    str,
    typer.Option(
        help="Add a sequence-level scale per frame (fused_* columns): 'online' (causal) or 'offline' "
        "(the whole sequence); frames without road get one too. A sequence is one folder's images "
        "or one video.",
    ),
    one_of(TEMPORAL_CHOICES),
]


@reports_errors
def predict(
    inputs: Inputs,
    depth_model: DepthModel = ...,
    arch: Arch = None,
    out: Out = ...,
    road_source: RoadSource = "ground",
    camera: CameraFile = None,
    calib: KittiCalib = None,
    cam: Cam = 2,
    intrinsics: Intrinsics = None,
    camera_height: CameraHeightOverride = None,
    pitch: Pitch = None,
    roll: Roll = None,
    bonnet_row: BonnetRow = None,
    framing: Framing = "auto",
    calibration: str = calibration_option(DEFAULT_CALIBRATION),
    output_grid: OutputGrid = "input",
    every: Every = 1,
    start: VideoStart = 0.0,
    end: VideoEnd = None,
    topic: BagTopic = None,
    camera_info_topic: CameraInfoTopic = None,
    video_out: VideoOut = None,
    mcap_out: McapOut = None,
    rerun: Rerun = None,
    pointcloud: Pointcloud = False,
    pointcloud_every: PointcloudEvery = 1,
    outputs: Outputs = ",".join(FRAME_FILES),
    pointcloud_max_depth: PointcloudMaxDepth = POINTCLOUD_MAX_DEPTH,
    batch_size: BatchSize = 4,
    road_every: RoadEvery = "1",
    device: Device = "auto",
    backend: Backend = "auto",
    overwrite: Overwrite = False,
    resume: Resume = False,
    ray: Ray = None,
    ray_workers: RayWorkers = None,
    interval_floor: IntervalFloor = None,
    temporal: Temporal = "none",
    stream_timeout: StreamTimeout = OPEN_TIMEOUT_S,
):
    """Metric depth for your images and videos: depth network, road source, calibration, per frame."""
    frame_files = _frame_files(outputs)
    check_video_span(start, end)
    check_framing_backend(framing, backend)
    check_calibration(calibration)
    schedule = parse_road_every(road_every, parse_road_spec(road_source, "--road-source", allow=("ground",)))
    _check_camera_options(camera, calib, intrinsics)
    from ..networks.downloads import resolve_depth_model

    resolve_depth_model(depth_model, "--depth-model", fetch=False)  # a path or a known release
    files, drive_calib = discover_inputs(inputs, cam, live=True, stream_timeout=stream_timeout)
    sizes = check_inputs(files, end, start, topic, camera_info_topic)
    frame_files = _check_run_files(files, ray, video_out, mcap_out, rerun, frame_files)
    stack = StackSpec(depth_model, road_source, arch, framing, device, backend, interval_floor, calibration)
    job = PredictJob(
        stack=stack,
        **_camera_options(camera, calib or drive_calib, cam, intrinsics),
        overrides=CameraOverrides(camera_height, pitch, roll, bonnet_row),
        options=PredictOptions(
            output_grid,
            pointcloud_every if pointcloud else 0,
            video_out is not None,
            max(batch_size, schedule.n),
            temporal,
            pointcloud_max_depth=pointcloud_max_depth,
            files=frame_files,
            road_every=schedule.n,
            refind=schedule.auto,
        ),
        selection=VideoSelection(every, start, end, topic, camera_info_topic),
    )
    chooser = job.chooser()
    for f in files:  # every camera checked before anything is written
        chooser(f.path, sizes[f.path])
    outputs_of_run = {"video_out": video_out, "mcap_out": mcap_out, "rerun": rerun}
    result = _run(job, files, sizes, out, ray, ray_workers, resume, overwrite, outputs_of_run)
    say(_summary_line(result, out, video_out))
    for group, row in result.static_bands.items():
        say(_bonnet_warning(group, row))


def _run(job, files, sizes, out: Path, ray, ray_workers, resume: bool, overwrite: bool, run_files: dict):
    """The job here or over Ray (``run_files``: --video-out, --mcap-out and --rerun, one run's)."""
    if ray is None:
        return run_job(
            job,
            files,
            out,
            resume=resume,
            overwrite=overwrite,
            sizes=sizes,
            progress=_progress,
            say=say,
            **run_files,
        )

    if resume and overwrite:
        raise UserError("give --overwrite or --resume, not both")
    if any(f.live is not None for f in files):
        raise UserError(
            "--ray spreads recorded inputs over workers; a live stream runs here (leave out --ray)"
        )
    return run_on_ray(job, files, out, ray, resume=resume, overwrite=overwrite, workers=ray_workers, say=say)


def _progress(total: int):
    return progress_bar(total, "predict")


def _bonnet_warning(group: str, row: int) -> str:
    return (
        f"warning: {group}: the rows from {row} down hardly change from frame to frame while the road "
        f"above them does: your own car's bonnet or dashboard? If so, run again with --bonnet-row {row} "
        f"(or bonnet_row: {row} in its camera file): without it the bonnet may be taken for road "
        "(README, 'Your own camera')"
    )


def _check_camera_options(camera: Path | None, calib: Path | None, intrinsics: str | None) -> None:
    if sum(x is not None for x in (camera, calib, intrinsics)) > 1:
        raise UserError("give one of --camera, --calib and --intrinsics")
    for option, path in (("--camera", camera), ("--calib", calib)):
        if path is not None and not path.is_file():
            raise UserError(f"{option} {path}: no such file")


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
    inputs = [f.path for f in files]
    for option, value, suffix in (
        ("--video-out", video_out, ".mp4"),
        ("--mcap-out", mcap_out, ".mcap"),
        ("--rerun", rerun, ".rrd"),
    ):
        if value is None:
            continue
        if ray is not None:
            raise UserError(f"{option} writes one file of one run: not with --ray")
        if option == "--rerun":
            require_packages("--rerun", ("rerun",), "rerun")

            if value == SPAWN:
                continue
        if option == "--mcap-out":
            require_packages("--mcap-out", ("rosbags",), "ros")
        check_output_file(Path(value), option, inputs=inputs, suffixes=(suffix,))
    if mcap_out is not None and "depth" not in frame_files:  # the MCAP is made from the depth files
        frame_files = tuple(kind for kind in ("depth", *frame_files) if kind in FRAME_FILES)
    return frame_files


__all__ = ["predict"]
