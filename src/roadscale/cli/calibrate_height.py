"""`roadscale calibrate-height`: the camera's height above the road from a drive and its speed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from ..camera import write_camera_file
from ..io.paths import check_output_file
from ..odometry.speed import SPEED_FORMATS
from ..road_spec import parse_road_spec
from ..runs.cameras import CameraChooser
from ..runs.height import MOTIONS, POSE_NETWORK, plan_height_run, run_height_plan
from ..runs.inputs import discover_inputs, estimate_frames
from ..runs.stack import StackSpec, build_stack
from .common import UserError, check_video_span, parse_intrinsics, reports_errors, say
from .options import (
    BagTopic,
    CameraInfoTopic,
    DepthModel,
    Framing,
    Intrinsics,
    KittiCalib,
    RoadSource,
    in_range,
)
from .progress import progress_bar

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

Input = Annotated[
    str, typer.Argument(help="A KITTI drive folder, a folder of images, a video or a ROS bag of one drive.")
]
Speed = Annotated[
    Path, typer.Option(help=f"Speed: {SPEED_FORMATS} (default: the input bag's own speed topic).")
]
SpeedTopic = Annotated[str, typer.Option(help="A bag's speed topic (default: its only one).")]
SpeedOffset = Annotated[
    float,
    typer.Option(help="Seconds to add to the speed's times to put them on the frames' clock."),
    in_range(-1e6, 1e6),
]
Camera = Annotated[
    Path, typer.Option(help="Camera file (its height is what is measured; K, size, mounting used).")
]
Fps = Annotated[
    float,
    typer.Option(help="Frames per second of an image folder without timestamps."),
    in_range(0, 1000, low_open=True),
]
Start = Annotated[
    float, typer.Option(help="Videos: first second to use (the speed file's clock)."), in_range(0, None)
]
End = Annotated[
    float,
    typer.Option(help="Videos: stop at this second (default: the end); a minute does."),
    in_range(0, None, low_open=True),
]
Every = Annotated[
    int,
    typer.Option(help="Pair frames N apart (the height was measured with 0.6-1.5 m of driving a pair)."),
    in_range(1, 1000),
]
Motion = Annotated[
    str,
    typer.Option(
        help="homography: the road's image motion gives the translation over the camera height "
        "(the depth network only finds the road); pnp: PnP on the predicted depth (measured -8% to "
        "+36% off on the benchmark drives; its interval includes that).",
    ),
]
PoseModel = Annotated[
    Path,
    typer.Option(
        help="A Monodepth2-style pose checkpoint trained with the depth network (pose_encoder.pth, "
        "pose.pth): its translation instead of the measured motion.",
    ),
]
Out = Annotated[Path, typer.Option("--out", "-o", help="Write the camera, with the measured height, here.")]


@reports_errors
def calibrate_height(
    input: Input,
    speed: Speed = None,
    speed_topic: SpeedTopic = None,
    speed_offset: SpeedOffset = 0.0,
    topic: BagTopic = None,
    camera_info_topic: CameraInfoTopic = None,
    depth_model: DepthModel = ...,
    road_source: RoadSource = "ground",
    camera: Camera = None,
    calib: KittiCalib = None,
    intrinsics: Intrinsics = None,
    fps: Fps = None,
    start: Start = 0.0,
    end: End = None,
    every: Every = 1,
    framing: Framing = "auto",
    motion: Motion = "homography",
    pose_model: PoseModel = None,
    out: Out = None,
):
    """Measure the camera's height: speed x time over the camera's translation in units of its
    height (the road's homography between frames), the median over the drive with a 90% interval."""
    if motion not in MOTIONS:
        raise UserError(f"--motion must be one of {', '.join(MOTIONS)}, got {motion!r}")
    if motion != "homography" and pose_model is not None:
        raise UserError("give --motion pnp or --pose-model, not both")
    method = POSE_NETWORK if pose_model is not None else MOTIONS[motion]
    check_video_span(start, end)
    parse_road_spec(road_source, "--road-source", allow=("ground",))
    if sum(x is not None for x in (camera, calib, intrinsics)) > 1:
        raise UserError("give one of --camera, --calib and --intrinsics")
    if out is not None:
        given = [p for p in (input, speed, camera, calib) if p is not None]
        check_output_file(out, "--out", inputs=given, suffixes=(".yaml", ".yml"))
    from ..networks.downloads import resolve_depth_model

    resolve_depth_model(depth_model, "--depth-model", fetch=False)
    if pose_model is not None and not pose_model.is_dir():
        raise UserError(f"--pose-model {pose_model}: no such checkpoint folder")
    files, drive_calib = discover_inputs([input])
    chooser = _chooser(camera, calib or drive_calib, intrinsics, (topic, camera_info_topic))
    plan = plan_height_run(
        input,
        files,
        speed,
        chooser,
        fps=fps,
        start=start,
        end=end,
        every=every,
        topic=topic,
        info_topic=camera_info_topic,
        speed_topic=speed_topic,
        speed_offset=speed_offset,
    )
    for note in plan.track.notes:
        say(f"speed: {note}")
    say(plan.pairs_note())
    estimate = _measure(plan, StackSpec(depth_model, road_source, framing=framing), pose_model, motion, say)
    say(
        f"camera height {estimate.camera_height:.3f} m (90% interval {estimate.low:.3f}-{estimate.high:.3f}) "
        f"from {estimate.pairs_used} of {estimate.pairs} frame pairs; {method.describe_error()} "
        "(docs/evaluation.md)"
    )
    if out is not None:
        note = f"camera height measured by roadscale calibrate-height from {input} and {speed or input}"
        write_camera_file(out, replace(plan.camera, camera_height=round(estimate.camera_height, 4)), note)
        say(f"wrote {out} (predict --camera reads it)")


def _measure(plan, spec, pose_model: Path | None, motion: str, say):
    """The plan's frames through the stack (and the pose network where given): the height estimate."""
    stack = build_stack(spec, say=say)
    pose = None
    if pose_model is not None:
        from ..networks import load_pose_model

        pose = load_pose_model(pose_model)
    total = estimate_frames(plan.files, plan.selection)
    with progress_bar(total, "calibrate-height") as bar:
        estimate, _ = run_height_plan(plan, stack.pipeline_for(plan.camera), bar.update, pose, motion)
    return estimate


def _chooser(camera: Path | None, kitti: Path | None, intrinsics: str | None, bag_topics: tuple):
    """The drive's camera: a camera file, intrinsics, a KITTI calibration, or a bag's CameraInfo."""
    use_kitti = kitti is not None and camera is None and intrinsics is None
    K = parse_intrinsics(intrinsics) if intrinsics else None
    return CameraChooser(camera, K, (kitti, 2) if use_kitti else None, bag_topics=bag_topics)


__all__ = ["calibrate_height"]
