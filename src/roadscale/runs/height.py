"""``roadscale calibrate-height`` as a library: a drive's frames and speed -> the camera's height.

Each frame goes through the ordinary pipeline (its road mask, its road plane in the depth's
unit); the speed file gives the metres driven between the frames' times (``calibration.height``).
Three ways to the camera's motion over its height (``motion``):

- ``"homography"`` (default): the road's own image motion between the framed images at their
  resolution (``odometry.road_plane_motion``) gives the translation in units of the camera height
  directly; the depth network only finds the road (its mask), so its depth's shape cannot bias h;
- ``"pnp"``: the translation in the depth's unit by PnP on the predicted depth
  (``odometry.depth_pnp_translation``), over frame t's road-plane distance in that unit;
- ``pose_model``: a Monodepth2-style pose network trained with the depth network (its translation
  shares the depth's unit), over the same plane distance.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..calibration.height import HeightEstimate, camera_height_from_motion, with_method_error
from ..camera import Camera
from ..errors import InputError
from ..geometry.disparity import disp_to_depth
from ..geometry.road_prior import RoadWindow
from ..io.bag import probe_bag
from ..io.video import probe_video
from ..odometry import (
    FrameClock,
    SpeedTrack,
    depth_pnp_translation,
    onto_frames_clock,
    read_speed,
    road_plane_motion,
)
from ..odometry.speed import read_kitti_timestamps
from .inputs import InputFile, VideoSelection, check_inputs, iter_frames

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = [
    "PairRow", "estimate_camera_height", "pose_translation", "MOTIONS", "MotionMethod", "POSE_NETWORK",
    "HeightPlan", "plan_height_run", "run_height_plan", "MEASURED_PAIR_TRAVEL",
]  # fmt: skip


@dataclass(frozen=True)
class MotionMethod:
    """One way to the camera's motion between frames, with what the benchmarks measured of it.

    Attributes:
        name: the ``--motion`` value.
        measured_error: (most under, most over) relative error of the height on the benchmark
            drives (docs/evaluation.md, "Camera height from vehicle speed"), or None where it was
            never measured; the printed interval includes it (``with_method_error``).
        where: the drives that error was measured on, for the message.
    """

    name: str
    measured_error: tuple[float, float] | None
    where: str

    def describe_error(self) -> str:
        if self.measured_error is None:
            return f"{self.name}: its error was never measured, so the interval is the pairs' spread only"
        low, high = self.measured_error
        return (
            f"the interval includes {self.name}'s error on {self.where} ({100 * low:+.1f}% to "
            f"{100 * high:+.1f}%), not only the pairs' spread"
        )


#: The ways ``estimate_camera_height`` measures the motion, by ``--motion`` name. The errors are
#: docs/evaluation.md's tables: six 30 s synthetic drives against the height under the car, and
#: KITTI drive 0023 against the LiDAR's 1.666 m (homography -2.1%, PnP +4.1%).
MOTIONS: dict[str, MotionMethod] = {
    "homography": MotionMethod("homography", (-0.021, 0.018), "six synthetic drives and KITTI 0023"),
    "pnp": MotionMethod("pnp", (-0.077, 0.357), "six synthetic drives and KITTI 0023"),
}
#: A pose checkpoint's translation in place of a measured motion (``--pose-model``).
POSE_NETWORK = MotionMethod("pose network", None, "")


def pose_translation(pose_model, image_t: np.ndarray, image_next: np.ndarray) -> float:
    """|t| of a Monodepth2 pose network from frame t to t+1, in its depth network's unit.

    ``image_t``, ``image_next``: (h, w, 3) uint8 at the network's size; the pose encoder takes the
    pair as 6 channels in [0, 1], frame t first (Monodepth2's order for a later source frame).
    """
    import torch

    pair = np.concatenate([image_t, image_next], axis=2).transpose(2, 0, 1)[None]
    x = torch.from_numpy(np.ascontiguousarray(pair)).float().div_(255.0)
    device = next(pose_model.parameters()).device
    with torch.no_grad():
        _, translation = pose_model(x.to(device))
    return float(translation[0, 0, 0].norm())


@dataclass(frozen=True)
class PairRow:
    """One frame pair: times (s), metres driven, the motion over the road distance, height (m).

    ``translation`` and ``plane_offset`` are in the depth's unit (PnP, pose network); with the
    homography ``translation`` is |t| / d itself and ``plane_offset`` 1.
    """

    frame: str
    t0: float
    t1: float
    distance_m: float
    translation: float
    plane_offset: float
    camera_height: float
    reason: str


@dataclass(frozen=True)
class _Observed:
    """One frame as a pair needs it: its image (undistorted) and window, the network's input, the
    road plane's distance in the depth's unit, and, for the motion chosen, its depth or road."""

    name: str
    time: float
    image: np.ndarray
    window: np.ndarray
    small: np.ndarray
    offset: float
    depth: np.ndarray | None
    road: np.ndarray | None


def _observe(pipeline, prior: np.ndarray | None, use_depth: bool, name: str, time: float, rgb) -> _Observed:
    """Frame ``rgb`` through the pipeline; ``prior``: the road window to keep the road mask in
    (homography), None for no road; ``use_depth``: keep the depth at the image part (PnP)."""
    view = pipeline.view
    image = pipeline.undistorted(rgb)
    window = view.window(image)
    result = pipeline.run_prepared(pipeline.prepare_windows([window]))[0]
    depth = None
    if use_depth:  # PnP back-projects frame t's keypoints at the image part's resolution
        r0, r1, c0, c1 = view.part
        scaled = disp_to_depth(result.disparity.astype(np.float64))[0].astype(np.float32)
        with np.errstate(divide="ignore"):
            depth = 1.0 / view.to_image(scaled, fill=0.0)[r0:r1, c0:c1]
        depth[~np.isfinite(depth)] = 0
    plane = result.calibration.plane
    offset = float(plane.offset) if result.calibration.ok and plane is not None else float("nan")
    road = None
    if prior is not None:
        road = (view.to_image(result.road_mask.astype(np.float32), fill=1.0) > 0.5) & prior
    return _Observed(name, time, image, window, result.image, offset, depth, road)


def _pair_row(
    a: _Observed, b: _Observed, speed: SpeedTrack, camera, K_window, motion: str, pose_model
) -> PairRow:
    """The height one frame pair gives: metres driven over the camera's motion, times the plane distance."""
    driven = speed.distance(a.time, b.time)
    offset = a.offset
    if pose_model is not None:
        moved, reason = pose_translation(pose_model, a.small, b.small), ""
    elif motion == "pnp":
        assert a.depth is not None  # PnP keeps each frame's depth
        pnp = depth_pnp_translation(a.window, b.window, a.depth, K_window)
        moved, reason = pnp.distance, ("" if pnp.ok else pnp.reason)
    else:
        assert a.road is not None  # the homography keeps each frame's road
        road_motion = road_plane_motion(
            a.image,
            b.image,
            a.road,
            camera.K,
            guess_ratio=driven / camera.camera_height,
            pitch_deg=camera.pitch_deg,
            roll_deg=camera.roll_deg,
        )
        moved, reason = road_motion.ratio, ("" if road_motion.ok else road_motion.reason)
        offset = 1.0  # |t| / d is already over the camera height
    if not np.isfinite(offset):
        reason = reason or "no_road"
    height = driven / moved * offset if not reason and moved > 0 else float("nan")
    return PairRow(a.name, a.time, b.time, driven, moved, offset, height, reason)


def estimate_camera_height(
    pipeline,
    frames: Iterable[tuple[str, float, np.ndarray]],
    speed: SpeedTrack,
    level: float = 0.9,
    progress: Callable | None = None,
    pose_model=None,
    motion: str = "homography",
) -> tuple[HeightEstimate, list[PairRow]]:
    """The camera height of one camera's drive.

    Args:
        pipeline: a ``MetricDepthPipeline`` of the drive's camera.
        frames: (name, time in seconds on the speed file's clock, (H, W, 3) uint8 RGB), in order.
        speed: the vehicle's speed (``odometry.read_speed``).
        pose_model: a ``networks.PoseModel`` of the depth network (``load_pose_model``), or None
            to measure the motion (``motion``).
        motion: "homography" or "pnp" (module docstring).
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {tuple(MOTIONS)}, got {motion!r}")
    view = pipeline.view
    camera = pipeline.camera.undistorted()
    r0, r1, c0, c1 = view.part  # the image part the network sees (its window without padding)
    K_window = camera.cropped(r0, c0, r1 - r0, c1 - c0).K
    # The road whose motion is fitted may lie in the paper's window (|X| < 3 m, Z < 30 m at the
    # nominal height and mounting): a road mask that spills onto pavements, kerbs and parking bays
    # adds pixels off the plane, and far road hardly moves. Inside the network's window the road
    # source's mask is intersected with it; outside (below it, in a tall image cropped to the
    # network's aspect), where the near road moves the most and no road source looks, the window
    # alone is taken as road, down to the car's own bonnet (Camera.bonnet_row).
    lane = RoadWindow(camera.camera_height, pitch_deg=camera.pitch_deg, roll_deg=camera.roll_deg)
    prior = lane.mask(camera.K, camera.size)
    if camera.bonnet_row is not None:
        prior[camera.bonnet_row :] = False
    use_depth = pose_model is None and motion == "pnp"
    use_road = pose_model is None and motion == "homography"
    previous = None
    rows: list[PairRow] = []
    for name, time, rgb in frames:
        current = _observe(pipeline, prior if use_road else None, use_depth, name, time, rgb)
        if previous is not None:
            rows.append(_pair_row(previous, current, speed, camera, K_window, motion, pose_model))
        previous = current
        if progress is not None:
            progress(1)
    estimate = camera_height_from_motion(
        [r.distance_m for r in rows],
        [r.translation for r in rows],
        [r.plane_offset for r in rows],
        level=level,
    )
    method = POSE_NETWORK if pose_model is not None else MOTIONS[motion]
    if method.measured_error is not None:
        estimate = with_method_error(estimate, method.measured_error)
    return estimate, rows


#: The metres of driving a frame pair spanned where the height was measured (docs/evaluation.md).
MEASURED_PAIR_TRAVEL = (0.6, 1.5)


@dataclass(frozen=True)
class HeightPlan:
    """A calibrate-height run, checked before any model loads (``plan_height_run``).

    Attributes:
        files: the drive's frames (images) or its one video (``runs.inputs.InputFile``).
        sizes: (H, W) of each input.
        camera: the drive's one ``Camera`` (its height is what is measured).
        times: the images' times (s, the speed file's clock), or None for a video.
        selection: the video's frames (every, start, end).
        track: the speed (``odometry.SpeedTrack``).
        travel_m: about how far the car drives between paired frames, at the median speed.
        typical_speed: that median speed, m/s.
        suggested_every: the ``--every`` that gives about 1 m a pair.
    """

    files: list[InputFile]
    sizes: dict
    camera: Camera
    times: list[float] | None
    selection: VideoSelection
    track: SpeedTrack
    travel_m: float
    typical_speed: float
    every: int
    suggested_every: int

    def pairs_note(self) -> str:
        """The log's line on the pairs: frames apart, metres, and advice off the measured range."""
        low, high = MEASURED_PAIR_TRAVEL
        advice = ""
        if self.travel_m > 0 and not low <= self.travel_m <= high:
            advice = f" (the height was measured with {low:g}-{high:g} m a pair"
            advice += (
                f": --every {self.suggested_every} gives about 1 m)"
                if self.suggested_every != self.every
                else ")"
            )
        return (
            f"pairs: frames {self.every} apart, about {self.travel_m:.2f} m of driving a pair at the median "
            f"{self.typical_speed:.1f} m/s" + advice
        )


def _frame_times(files) -> list[float] | None:
    """KITTI frames' own timestamps (image_0X/timestamps.txt beside data/), else None."""
    stamps = files[0].path.parent.parent / "timestamps.txt"
    if files[0].path.parent.name != "data" or not stamps.is_file():
        return None
    times = read_kitti_timestamps(stamps)
    unnumbered = [f.path.name for f in files if not f.path.stem.isdecimal()]
    if unnumbered:
        raise InputError(
            f"{unnumbered[0]}: not a KITTI frame number, so it cannot be matched to a line of {stamps}; "
            "name the frames 0000000000.png, 0000000001.png, ... or give a folder without timestamps.txt "
            "and --fps"
        )
    index = [int(f.path.stem) for f in files]
    if max(index) >= len(times):
        raise InputError(f"{stamps}: has {len(times)} timestamps, frame {max(index)} needs more")
    return [float(times[i]) for i in index]


@dataclass(frozen=True)
class _Drive:
    """The frames' clock and span: ``clock`` (``odometry.FrameClock``), the images' times (None for
    a video or bag, whose frames carry their own), the span the speed must cover (None where a
    video does not say), and the time between successive frames (s)."""

    clock: FrameClock
    times: list[float] | None
    span: tuple[float, float] | None
    interval: float


def _stream_drive(stream: InputFile, start: float, end: float | None, topics: tuple) -> _Drive:
    """A video's or bag's clock and span from ``start`` to ``end`` (seconds after its first frame)."""
    if stream.kind == "bag":
        info = probe_bag(stream.path, *topics)
        recorded = (info.count - 1) / info.rate if info.rate else 0.0
        last = recorded if end is None else min(end, recorded)
        stamps = (info.first_stamp + start, info.first_stamp + last)
        return _Drive(FrameClock(True, info.first_stamp), None, stamps, 1.0 / info.rate if info.rate else 0.0)

    video = probe_video(stream.path)
    duration = video.duration_s  # past --start: runs.inputs.check_inputs
    stop = end if duration is None else (duration if end is None else min(end, duration))
    span = (start, stop) if stop is not None else None
    return _Drive(FrameClock(False, 0.0, video.creation_time), None, span, 1.0 / video.fps)


def _image_drive(source: str, files: list[InputFile], fps: float | None) -> _Drive:
    """Images' clock: a KITTI drive's timestamps (UTC), else frame k at k / ``fps``."""
    kitti = _frame_times(files)
    if kitti is None and fps is None:
        raise InputError(f"{source}: the frames have no timestamps; give --fps")
    times = kitti if kitti is not None else [k / fps for k in range(len(files))]  # type: ignore[operator]
    interval = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    return _Drive(FrameClock(kitti is not None, times[0]), times, (min(times), max(times)), interval)


def plan_height_run(
    source: str,
    files: list[InputFile],
    speed_file,
    chooser,
    *,
    fps: float | None = None,
    start: float = 0.0,
    end: float | None = None,
    every: int = 1,
    topic: str | None = None,
    info_topic: str | None = None,
    speed_topic: str | None = None,
    speed_offset: float = 0.0,
) -> HeightPlan:
    """Everything of a calibrate-height run that needs no network: the frames' checks, their one
    camera (``chooser``: a ``runs.cameras.CameraChooser``), their times, the speed covering them.

    ``files``: ``source``'s frames (``runs.inputs.discover_inputs``): images, or one video or bag
    (``topic``, ``info_topic``: its image and CameraInfo topics). ``speed_file``: what
    ``odometry.read_speed`` reads (``speed_topic``: a bag's), None for the input bag's own
    speed topic; its clock is tied to the frames' (``odometry.onto_frames_clock``), moved by
    ``speed_offset`` seconds. Raises InputError (one line) for frames of several cameras or
    several videos, images without times or ``fps``, a ``start``/``end`` on images, a speed that
    does not cover the frames.
    """
    streams = [f for f in files if f.kind in ("video", "bag")]
    if streams and len(files) > 1:
        raise InputError(
            f"{source}: calibrate-height reads one drive: one video, one bag or a folder of images"
        )
    if speed_file is None:
        if not streams or streams[0].kind != "bag":
            raise InputError(f"{source}: give --speed (the input is no bag with a speed topic)")
        speed_file = streams[0].path
    speed = read_speed(speed_file, speed_topic)  # first: a wrong speed file is the cheapest refusal
    sizes = check_inputs(files, end, start, topic, info_topic)
    cameras = {f.path: chooser(f.path, sizes[f.path]) for f in files}
    if len(set(cameras.values())) != 1:
        raise InputError(f"{source}: the frames have more than one camera; give one drive of one camera")
    if not streams and (start > 0 or end is not None):
        raise InputError(f"{source}: --start and --end choose a part of a video or bag; this input has none")
    drive = (
        _stream_drive(streams[0], start, end, (topic, info_topic))
        if streams
        else _image_drive(source, files, fps)
    )
    track = onto_frames_clock(speed, drive.clock, speed_offset)
    if drive.span is not None:
        # A video's last frame starts one frame before its end: 0.5 s of slack at the end for it.
        track.check_covers(*drive.span, end_slack=0.5 if streams else 0.0)
    t0, t1 = drive.span if drive.span is not None else (float(track.times[0]), float(track.times[-1]))
    typical = float(np.median(np.interp(np.linspace(t0, t1, 101), track.times, track.speeds)))
    travel = every * drive.interval * typical
    times = drive.times
    if times is not None:  # images: every Nth one (a video's frames are chosen as it decodes)
        files, times = files[::every], times[::every]
    suggested = max(1, round(every / travel)) if travel > 0 else every  # about 1 m a pair
    selection = VideoSelection(every if streams else 1, start, end, topic, info_topic)
    camera = next(iter(cameras.values()))
    return HeightPlan(files, sizes, camera, times, selection, track, travel, typical, every, suggested)


def run_height_plan(
    plan: HeightPlan, pipeline, progress: Callable | None = None, pose_model=None, motion: str = "homography"
) -> tuple[HeightEstimate, list[PairRow]]:
    """The camera height of a planned drive, through ``pipeline`` (``Stack.pipeline_for(plan.camera)``)."""

    def frames():
        items = iter_frames(plan.files, lambda path, size: plan.camera, plan.sizes, plan.selection)
        for k, item in enumerate(items):
            t = item.timestamp if item.timestamp is not None else plan.times[k]
            yield item.name, t, item.load()

    return estimate_camera_height(
        pipeline, frames(), plan.track, progress=progress, pose_model=pose_model, motion=motion
    )
