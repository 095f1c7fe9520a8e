"""`roadscale adapt`: fine-tune a depth network on your own drives; OUT is a checkpoint folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..adapt import run_adapt
from ..adapt.frames import frame_step
from ..adapt.run import AdaptSpec, check_pose_network, percent
from ..io.paths import check_output_folder
from ..io.video import probe_video
from ..road_spec import parse_road_spec
from ..runs.cameras import CameraChooser, CameraOverrides
from ..runs.inputs import VideoSelection, check_inputs, discover_inputs
from ..runs.stack import StackSpec
from .common import UserError, check_video_span, parse_intrinsics, reports_errors, say
from .options import (
    BagTopic,
    CameraFile,
    CameraHeightOverride,
    CameraInfoTopic,
    DepthModel,
    Device,
    Framing,
    Intrinsics,
    KittiCalib,
    Pitch,
    RoadSource,
    Roll,
    VideoEnd,
    VideoStart,
    in_range,
)
from .progress import progress_bar

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

Inputs = Annotated[
    list[str], typer.Argument(help="Drives of one camera: videos, folders of images in order, ROS bags.")
]
Out = Annotated[
    Path, typer.Option("--out", "-o", help="The adapted checkpoint folder (predict --depth-model takes it).")
]
Steps = Annotated[
    int, typer.Option(help="Stop after this many training steps (0: the minutes decide)."), in_range(0)
]
Minutes = Annotated[
    float,
    typer.Option(help="Stop training after this many minutes (0: the steps decide)."),
    in_range(0, 100_000),
]
BatchSize = Annotated[int, typer.Option(help="Training samples a step."), in_range(1, 256)]
LearningRate = Annotated[float, typer.Option(help="Adam's learning rate."), in_range(0, 1, low_open=True)]
PoseWarmup = Annotated[
    int,
    typer.Option(
        help="Steps at the start that train the pose network alone, the depth network frozen: needed "
        "when the checkpoint ships no pose network (pose_encoder.pth, pose.pth), e.g. 300.",
    ),
    in_range(0),
]
RoadWeight = Annotated[
    float,
    typer.Option(
        help="The road term's weight: each frame's road plane held at the drive's median road distance "
        "(the road scale one scale across the drive); 0: the Monodepth2 recipe alone.",
    ),
    in_range(0, 100),
]
Samples = Annotated[
    int,
    typer.Option(help="Training frames sampled across the drives (each with its neighbours)."),
    in_range(3),
]
Every = Annotated[
    int,
    typer.Option(
        help="Videos and bags: keep every Nth frame, neighbours N frames apart (0: a video's frames at "
        "about 10 a second, KITTI's rate: every 3rd of a 30 fps video).",
    ),
    in_range(0, 1000),
]
Seed = Annotated[
    int, typer.Option(help="Seed of the sampling order and augmentation."), in_range(0, 2**32 - 1)
]
Resume = Annotated[bool, typer.Option(help="Continue an interrupted adapt run in OUT (the same inputs).")]


@reports_errors
def adapt(
    inputs: Inputs,
    depth_model: DepthModel = ...,
    out: Out = ...,
    road_source: RoadSource = "ground",
    camera: CameraFile = None,
    calib: KittiCalib = None,
    intrinsics: Intrinsics = None,
    camera_height: CameraHeightOverride = None,
    pitch: Pitch = None,
    roll: Roll = None,
    framing: Framing = "auto",
    steps: Steps = 0,
    minutes: Minutes = AdaptSpec.minutes,
    batch_size: BatchSize = AdaptSpec.batch_size,
    learning_rate: LearningRate = AdaptSpec.learning_rate,
    pose_warmup: PoseWarmup = 0,
    road_weight: RoadWeight = AdaptSpec.road_weight,
    samples: Samples = AdaptSpec.max_samples,
    every: Every = 0,
    start: VideoStart = 0.0,
    end: VideoEnd = None,
    topic: BagTopic = None,
    camera_info_topic: CameraInfoTopic = None,
    seed: Seed = AdaptSpec.seed,
    device: Device = "auto",
    resume: Resume = False,
):
    """Teach the depth network your camera: self-supervised fine-tuning on your own drives, in the
    framing predict shows it, with the road as a metre stick; OUT is a checkpoint folder."""
    check_video_span(start, end)
    if not steps and not minutes:
        raise UserError("give a budget: --steps N or --minutes M")
    parse_road_spec(road_source, "--road-source", allow=("ground",))
    if sum(x is not None for x in (camera, calib, intrinsics)) > 1:
        raise UserError("give one of --camera, --calib and --intrinsics")
    from ..networks.downloads import resolve_depth_model

    folder = resolve_depth_model(depth_model, "--depth-model", fetch=False)
    if folder is not None:  # a release not downloaded yet is checked once it is
        check_pose_network(folder, pose_warmup)
    files, drive_calib = discover_inputs(inputs)
    _check_out(out, files, resume)
    sizes = check_inputs(files, end, start, topic, camera_info_topic)
    every = every or _every_for(files)
    overrides = CameraOverrides(camera_height, pitch, roll)
    chooser = _chooser(camera, calib or drive_calib, intrinsics, overrides, (topic, camera_info_topic))
    for f in files:  # every camera checked before anything is written
        chooser(f.path, sizes[f.path])

    spec = AdaptSpec(
        files=tuple(files),
        chooser=chooser,
        stack=StackSpec(depth_model, road_source, framing=framing, device=device, calibration="scale"),
        selection=VideoSelection(every, start, end, topic, camera_info_topic),
        steps=steps,
        minutes=minutes,
        batch_size=batch_size,
        learning_rate=learning_rate,
        seed=seed,
        pose_warmup=pose_warmup,
        road_weight=road_weight,
        max_samples=samples,
        device=device,
    )
    result = run_adapt(spec, out, sizes, resume=resume, say=say, progress=_progress)
    say(
        f"adapted in {result.steps} steps: loss {result.last.get('loss', float('nan')):.4f}; road scale "
        f"spread {percent(result.spread_before)} before, {percent(result.spread_after)} after; "
        f"checkpoint {out} (roadscale predict ... --depth-model {out})"
    )


def _every_for(files) -> int:
    """The --every of the fastest video among the inputs (``adapt.frames.frame_step``), said once."""
    rates = [probe_video(f.path).fps for f in files if f.kind == "video"]
    every = frame_step(max(rates)) if rates else 1
    if rates:
        say(f"--every {every}: the video's {max(rates):g} frames a second kept at about 10 a second")
    return every


def _progress(total, desc: str):
    return progress_bar(total, desc)


def _check_out(out: Path, files, resume: bool) -> None:
    check_output_folder(out, "--out", inputs=[f.path for f in files])
    if out.is_dir() and any(out.iterdir()) and not resume:
        raise UserError(
            f"--out {out}: not empty; give --resume to continue an adapt run there, or another --out"
        )


def _chooser(camera, kitti, intrinsics, overrides: CameraOverrides, bag_topics: tuple):
    K = parse_intrinsics(intrinsics) if intrinsics else None
    use_kitti = kitti is not None and camera is None and K is None
    return CameraChooser(camera, K, (kitti, 2) if use_kitti else None, overrides, bag_topics=bag_topics)


__all__ = ["adapt"]
