"""`roadscale calibrate-height`: the camera's height above the road from a drive and its speed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import typer
from tqdm import tqdm

from ..io.paths import check_output_file
from ..road_spec import parse_road_spec
from .common import UserError, check_range, check_video_span, console, parse_intrinsics, reports_errors


def _frame_times(files, fps: float | None) -> list[float] | None:
    """KITTI frames' own timestamps (image_0X/timestamps.txt beside data/), else None."""
    from ..odometry.speed import read_kitti_timestamps

    stamps = files[0].path.parent.parent / "timestamps.txt"
    if files[0].path.parent.name == "data" and stamps.is_file():
        times = read_kitti_timestamps(stamps)
        unnumbered = [f.path.name for f in files if not f.path.stem.isdecimal()]
        if unnumbered:
            raise UserError(
                f"{unnumbered[0]}: not a KITTI frame number, so it cannot be matched to a line of {stamps}; "
                "name the frames 0000000000.png, 0000000001.png, ... or give a folder without timestamps.txt "
                "and --fps"
            )
        index = [int(f.path.stem) for f in files]
        if max(index) >= len(times):
            raise UserError(f"{stamps}: has {len(times)} timestamps, frame {max(index)} needs more")
        return [float(times[i]) for i in index]
    return None


def _check_speed_covers(track, video, info, times, start: float, end: float | None):
    """Before any model loads: the speed file must cover the frames' times (a video's from --start
    to --end; ``info`` its ``probe_video``). Returns that span (t0, t1) in seconds, or None where
    a video does not say."""
    if video is not None:
        duration = info.duration_s
        if duration is not None and start >= duration:
            raise UserError(f"{video.path}: --start {start:g} s is past the video's end ({duration:.2f} s)")
        stop = end if duration is None else (duration if end is None else min(end, duration))
        span = (start, stop) if stop is not None else None
    else:
        span = (min(times), max(times))
    if span is not None:
        # A video's last frame starts one frame before its end: 0.5 s of slack at the end for it.
        track.check_covers(*span, end_slack=0.5 if video is not None else 0.0)
    return span


def _median_speed(track, span) -> float:
    """The median speed (m/s) over ``span`` (the whole file where a video does not say)."""
    t0, t1 = span if span is not None else (float(track.times[0]), float(track.times[-1]))
    return float(np.median(np.interp(np.linspace(t0, t1, 101), track.times, track.speeds)))


#: The metres of driving a frame pair spanned where the height was measured (docs/evaluation.md).
MEASURED_PAIR_TRAVEL = (0.6, 1.5)


@reports_errors
def calibrate_height(
    input: str = typer.Argument(
        ..., help="A KITTI drive folder, a folder of images or a video of one drive."
    ),
    speed: Path = typer.Option(
        ...,
        help="Speed: a CSV with time (s) and speed (m/s; or speed_kmh, speed_mph), or a KITTI OXTS folder.",
    ),
    depth_model: str = typer.Option(
        ..., help="Checkpoint folder, official release name, or shipped (the package's own)."
    ),
    road_source: str = typer.Option("ground", help="'ground' or a road model KIND[:PATH[@HxW]]."),
    camera: Path = typer.Option(
        None, help="Camera file (its height is what is measured; K, size, mounting used)."
    ),
    calib: Path = typer.Option(None, help="KITTI calibration file (default: beside a KITTI drive folder)."),
    intrinsics: str = typer.Option(None, help="fx,fy,cx,cy in pixels of the images as they are."),
    fps: float = typer.Option(None, help="Frames per second of an image folder without timestamps."),
    start: float = typer.Option(0.0, help="Videos: first second to use (the speed file's clock)."),
    end: float = typer.Option(None, help="Videos: stop at this second (default: the end); a minute does."),
    every: int = typer.Option(
        1, help="Pair frames N apart (the height was measured with 0.6-1.5 m of driving a pair)."
    ),
    framing: str = typer.Option("auto", help="auto, focal, crop, pad or squash (as predict)."),
    motion: str = typer.Option(
        "homography",
        help="homography: the road's image motion gives the translation over the camera height "
        "(the depth network only finds the road); pnp: PnP on the predicted depth (measured -8% to "
        "+36% off on the benchmark drives; its interval includes that).",
    ),
    pose_model: Path = typer.Option(
        None,
        help="A Monodepth2-style pose checkpoint trained with the depth network (pose_encoder.pth, "
        "pose.pth): its translation instead of the measured motion.",
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Write the camera, with the measured height, here."),
):
    """Measure the camera's height: speed x time over the camera's translation in units of its
    height (the road's homography between frames), the median over the drive with a 90% interval."""
    from ..runs.height import MOTIONS, POSE_NETWORK

    if motion not in MOTIONS:
        raise UserError(f"--motion must be one of {', '.join(MOTIONS)}, got {motion!r}")
    method = POSE_NETWORK if pose_model is not None else MOTIONS[motion]
    if motion != "homography" and pose_model is not None:
        raise UserError("give --motion pnp or --pose-model, not both")
    check_range("--fps", fps, 0, 1000, low_open=True, allow_none=True)
    check_video_span(start, end)
    check_range("--every", every, 1, 1000)
    parse_road_spec(road_source, "--road-source", allow=("ground",))
    if sum(x is not None for x in (camera, calib, intrinsics)) > 1:
        raise UserError("give one of --camera, --calib and --intrinsics")
    if out is not None:
        check_output_file(out, "--out", inputs=[input, speed, camera, calib], suffixes=(".yaml", ".yml"))
    from ..networks.downloads import resolve_depth_model
    from ..odometry import read_speed
    from ..runs.cameras import CameraChooser
    from ..runs.inputs import VideoSelection, check_inputs, discover_inputs, estimate_frames, iter_frames

    resolve_depth_model(depth_model, "--depth-model", fetch=False)
    if pose_model is not None and not pose_model.is_dir():
        raise UserError(f"--pose-model {pose_model}: no such checkpoint folder")
    track = read_speed(speed)
    files, drive_calib = discover_inputs([input])
    sizes = check_inputs(files, end)
    kitti = calib or drive_calib
    chooser = CameraChooser(
        camera, parse_intrinsics(intrinsics) if intrinsics else None,
        (kitti, 2) if kitti is not None and camera is None and intrinsics is None else None,
    )  # fmt: skip
    cams = {f.path: chooser(f.path, sizes[f.path]) for f in files}
    if len(set(cams.values())) != 1:
        raise UserError(f"{input}: the frames have more than one camera; give one drive of one camera")
    cam = next(iter(cams.values()))
    videos = [f for f in files if f.kind == "video"]
    if not videos and (start > 0 or end is not None):
        raise UserError(f"{input}: --start and --end choose a part of a video; this input has none")
    times = None if videos else _frame_times(files, fps)
    if times is None and not videos:
        if fps is None:
            raise UserError(f"{input}: the frames have no timestamps; give --fps")
        times = [k / fps for k in range(len(files))]
    info = None
    if videos:
        from ..io.video import probe_video

        info = probe_video(videos[0].path)
    span = _check_speed_covers(track, videos[0] if videos else None, info, times, start, end)
    if info is not None:
        interval = 1.0 / info.fps
    else:
        interval = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    typical = _median_speed(track, span)
    travel = every * interval * typical
    if not videos:
        files, times = files[::every], times[::every]
    low, high = MEASURED_PAIR_TRAVEL
    suggested = max(1, round(every / travel)) if travel > 0 else every  # about 1 m a pair
    advice = ""
    if travel > 0 and not low <= travel <= high:
        advice = f" (the height was measured with {low:g}-{high:g} m a pair"
        advice += f": --every {suggested} gives about 1 m)" if suggested != every else ")"
    console.print(
        f"pairs: frames {every} apart, about {travel:.2f} m of driving a pair at the median {typical:.1f} m/s"
        + advice,
        markup=False,
        highlight=False,
    )
    from ..networks import load_depth_model
    from ..networks.backends import check_backend, compile_depth_model
    from ..pipeline import MetricDepthPipeline
    from ..road_sources import road_source_from_spec
    from ..runs.height import estimate_camera_height
    from ..runs.job import auto_framing_note

    say = lambda text: console.print(text, markup=False, highlight=False)  # noqa: E731
    model = compile_depth_model(load_depth_model(resolve_depth_model(depth_model, fetch=True, say=say)),
                                check_backend("auto"))  # fmt: skip
    pipeline = MetricDepthPipeline(model, road_source_from_spec(road_source, say=say), cam, framing)
    if framing == "auto":
        say(auto_framing_note(pipeline.framing))
    pose = None
    if pose_model is not None:
        from ..networks import load_pose_model

        pose = load_pose_model(pose_model)

    selection = VideoSelection(every if videos else 1, start, end)

    def frames():
        for k, item in enumerate(iter_frames(files, lambda path, size: cam, sizes, selection)):
            t = item.timestamp if item.timestamp is not None else times[k]
            yield item.name, t, item.load()

    total = estimate_frames(files, selection)
    with tqdm(total=total, desc="calibrate-height", unit="frame", disable=None) as bar:
        estimate, rows = estimate_camera_height(
            pipeline, frames(), track, progress=bar.update, pose_model=pose, motion=motion
        )
    console.print(
        f"camera height {estimate.camera_height:.3f} m (90% interval {estimate.low:.3f}-{estimate.high:.3f}) "
        f"from {estimate.pairs_used} of {estimate.pairs} frame pairs; {method.describe_error()} "
        "(docs/evaluation.md)",
        markup=False,
        highlight=False,
    )
    if out is not None:
        from ..camera import write_camera_file

        note = f"camera height measured by roadscale calibrate-height from {input} and {speed}"
        write_camera_file(out, replace(cam, camera_height=round(estimate.camera_height, 4)), note)
        console.print(f"wrote {out} (predict --camera reads it)", markup=False, highlight=False)


__all__ = ["calibrate_height"]
