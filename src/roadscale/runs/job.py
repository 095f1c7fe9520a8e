"""One ``predict`` job as a value: everything a process (or a Ray worker) needs to run it.

``PredictJob`` holds the options (paths and numbers only, so it pickles to another machine);
``run_job`` does the work for a list of inputs into one run folder: the cameras, the inference
stack (``runs.stack``), the pipelined chain (``runs.predict.run_predict``), the metric-depth video. The
command line validates the options, builds a job and calls ``run_job`` (or ``runs.distributed``).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..calibration.result import CalibrationKind
from ..calibration.shift import HORIZON_NOTE
from ..errors import InputError
from ..io.bag import probe_bag
from ..io.live import LiveSource
from ..io.paths import file_sha256
from ..io.rrd import RerunRecording
from ..io.run_folder import RunFolder
from ..io.video import probe_video
from .cameras import CameraChooser, CameraOverrides
from .inputs import InputFile, VideoSelection, check_inputs, estimate_frames, input_names, iter_frames
from .predict import PREDICT_OUTPUTS, PredictOptions, PredictOutputs, run_predict, write_mcap, write_video
from .stack import StackSpec, auto_framing_note, build_stack  # noqa: F401 (auto_framing_note: re-exported)

__all__ = ["PredictJob", "auto_framing_note", "run_job"]


@dataclass(frozen=True)
class PredictJob:
    """The options of a predict run (README, "Command line"), validated by the caller.

    Attributes:
        stack: the inference options (depth model, road source, framing, backend, device, floor).
        camera_file, intrinsics, kitti_calib: the run's camera (one of them, or none when every
            input has its own camera file); ``intrinsics`` as fx, fy, cx, cy.
        overrides: the command line's camera height, mounting and bonnet row.
    """

    stack: StackSpec
    camera_file: str | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    kitti_calib: tuple[str, int] | None = None
    overrides: CameraOverrides = CameraOverrides()
    options: PredictOptions = PredictOptions()
    selection: VideoSelection = VideoSelection()

    def chooser(self) -> CameraChooser:
        K = None
        if self.intrinsics is not None:
            fx, fy, cx, cy = self.intrinsics
            K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        calib = (Path(self.kitti_calib[0]), self.kitti_calib[1]) if self.kitti_calib else None
        return CameraChooser(
            Path(self.camera_file) if self.camera_file else None,
            K,
            calib,
            self.overrides,
            bag_topics=(self.selection.topic, self.selection.info_topic),
        )

    def settings(self) -> dict:
        """What the run folder's manifest records (``--resume`` refuses other values)."""
        stack = self.stack.settings()
        return {
            **{k: stack[k] for k in ("depth_model", "arch", "road_source")},
            "camera_file": file_sha256(self.camera_file) if self.camera_file else None,
            "camera_height": self.overrides.camera_height,
            "pitch_deg": self.overrides.pitch_deg,
            "roll_deg": self.overrides.roll_deg,
            "framing": stack["framing"],
            "video": {
                "every": self.selection.every,
                "start": self.selection.start,
                "end": self.selection.end,
                # only when given: manifests written before bags were read still resume
                **{
                    k: v
                    for k, v in (("topic", self.selection.topic), ("info_topic", self.selection.info_topic))
                    if v is not None
                },
            },
            **{k: stack[k] for k in ("device", "backend", "interval_floor", "calibration")},
            **self.options.settings(),
            # only when given: manifests written before the option existed still resume
            **({"bonnet_row": self.overrides.bonnet_row} if self.overrides.bonnet_row else {}),
        }  # cameras are in each frame's key; --temporal only adds columns, recomputed from the rows


def run_job(
    job: PredictJob,
    files: list[InputFile],
    out: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    names: list[str] | None = None,
    sizes: dict | None = None,
    video_out: Path | None = None,
    mcap_out: Path | None = None,
    rerun: str | None = None,
    progress: Callable | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> PredictOutputs:
    """Run ``job`` on ``files`` into the run folder ``out``; the rows, and how many frames were computed.

    ``names``: the inputs' output names (default: from their paths; a distributed run passes the
    names the whole input list gives). ``sizes``: ``check_inputs(files)`` when the caller has it.
    ``rerun``: a ``.rrd`` path or "spawn" (``io.rrd.RerunRecording``), streamed as frames come.
    """
    live = [f.live for f in files if f.live is not None]
    if live:
        job = _live_job(job, resume, say)
    sizes = sizes if sizes is not None else check_inputs(files, job.selection.end, job.selection.start)
    chooser = job.chooser()
    cameras = {f.path: chooser(f.path, sizes[f.path]) for f in files}  # every camera checked up front
    run = RunFolder(
        out,
        "predict",
        job.settings(),
        PREDICT_OUTPUTS,
        overwrite=overwrite,
        resume=resume,
        inputs=[f.path for f in files],
    )
    run.check()  # before any model loads
    stack = build_stack(job.stack, say=say)
    if job.options.refind:
        say(
            f"--road-every auto: the road source ({job.stack.road.kind}) on every {job.options.road_every} "
            "frames of a sequence, by its cost; a frame whose held road calibrates badly finds its own"
        )
    used = _cameras_used(files, chooser, stack, names, say)
    items = iter_frames(files, lambda path, size: cameras[path], sizes, job.selection, names=names)
    with run:
        run.annotate("cameras", used)
        total = estimate_frames(files, job.selection)
        options = replace(job.options, fused_jitter=stack.fused_jitter)
        sinks = () if rerun is None else (_RerunSink(RerunRecording(rerun), options.pointcloud_max_depth),)
        try:
            with _live_streams(live, say):
                result = run_predict(items, run, stack.pipeline_for, options, progress, total, sinks=sinks)
        except BaseException:
            for sink in sinks:
                sink.recording.close(keep=False)  # no half a recording: a resumed run writes it whole
            raise
        for sink in sinks:
            sink.recording.close()
        if video_out is not None:
            write_video(run.path, result.rows, video_out, _video_fps(files, job.selection))
        if mcap_out is not None:

            def K_of(row: dict):
                camera = cameras[Path(row["image"])]
                if job.options.output_grid == "input":
                    return camera.undistorted().K
                return stack.pipeline_for(camera).K

            write_mcap(run.path, result.rows, mcap_out, K_of)
        if live:
            run.annotate("live", [_live_record(source) for source in live])
    if job.options.refind:
        say(
            f"--road-every auto: {stack.roads_found_again()} of {result.computed} frames found their road "
            "again"
        )
    if live:
        _live_summary(live, result.rows, say)
    return result


def _live_job(job: PredictJob, resume: bool, say: Callable[[str], None]) -> PredictJob:
    """A live stream's run: one frame a batch, the newest frame each time (``PredictOptions.latest_frame``);
    refused where a recorded input's options make no sense."""
    if resume:
        raise InputError(
            "a live stream cannot be resumed (its frames are gone): give a new -o, or --overwrite"
        )
    if job.selection.every != 1 or job.selection.start:
        raise InputError(
            "--every and --start are for recorded files; a live stream gives its newest frame each time "
            "(--end S stops it after S seconds)"
        )
    if job.options.batch_size != 1:
        say("live stream: one frame a network call (the newest; frames that come meanwhile are dropped)")
    return replace(job, options=replace(job.options, batch_size=1, latest_frame=True))


@contextmanager
def _live_streams(sources: list[LiveSource], say: Callable[[str], None]) -> Iterator[None]:
    """While the frames run: Ctrl-C or SIGTERM ends the live streams at their next frame, so the run
    finishes as if they had ended (every frame taken is written, the tables and the manifest are
    whole); a second signal does what it did before (Ctrl-C: interrupt). After: the streams closed."""
    wanted = (signal.SIGINT, signal.SIGTERM)
    before = {}
    # Signals reach the main thread only (a library caller's thread keeps its own handling).
    if sources and threading.current_thread() is threading.main_thread():
        before = {number: signal.getsignal(number) for number in wanted}

    def end(number, frame) -> None:
        for other, handler in before.items():
            signal.signal(other, handler)
        name = signal.Signals(number).name
        say(f"{name}: ending the live stream after the frames taken so far")
        for source in sources:
            source.stop(f"stopped by {name}")

    for number in before:
        signal.signal(number, end)
    try:
        yield
    finally:
        for number, handler in before.items():
            signal.signal(number, handler)
        for source in sources:
            source.close()


def _live_record(source: LiveSource) -> dict:
    """The manifest's record of a live stream: what it gave and why it ended."""
    return {
        "source": source.label,
        "fps": source.fps,
        "frames_decoded": source.decoded,
        "frames_taken": source.taken,
        "frames_dropped": source.dropped,
        "ended": source.ended,
    }


def _live_summary(sources: list[LiveSource], rows: list[dict], say: Callable[[str], None]) -> None:
    """What each live stream gave (frames, drops, why it ended) and the latency; a stream whose frame
    size changed ends the run with an error after its frames are written."""
    latencies = np.array([row["latency_ms"] for row in rows if row.get("latency_ms") is not None])
    if latencies.size:
        p50, p95 = np.percentile(latencies, [50, 95])
        say(f"live latency (decode to files written): median {p50:.0f} ms, 95th percentile {p95:.0f} ms")
    for source in sources:
        record = _live_record(source)
        taken, decoded, why = record["frames_taken"], record["frames_decoded"], record["ended"] or "stopped"
        say(f"{source.label}: {taken} of {decoded} frames taken, {source.dropped} dropped; {why}")
        if source.size_changed:
            raise InputError(f"{source.label}: {why}; the run ended there, its {len(rows)} frames written")


@dataclass
class _RerunSink:
    """``--rerun``: each frame into the recording; a frame an earlier run computed only by its row."""

    recording: RerunRecording
    max_depth: float

    def computed(self, item, ordinal: int, result, row: dict) -> None:
        self.recording.frame(
            ordinal,
            item.timestamp,
            result.image,
            result.K,
            result.metric_depth,
            result.road_mask,
            row,
            self.max_depth,
        )

    def reused(self, item, ordinal: int, row: dict) -> None:
        self.recording.scalars(ordinal, row.get("timestamp"), row)


def _cameras_used(files, chooser, stack, names, say) -> dict:
    """The manifest's record of each input's camera as used (``runs.cameras.CameraUse`` and how the
    network is shown it); every default taken and every far camera said once."""
    said: set[str] = set()
    used = {}
    for file, name in zip(files, names or input_names([f.path for f in files]), strict=True):
        use = chooser.used[file.path]
        shown, warning = stack.describe(use.camera)
        used[name] = {**use.record(), **shown}
        notes = [f"camera: {note}" for note in use.notes()] + ([warning] if warning else [])
        if stack.calibration is CalibrationKind.SCALE_SHIFT and "pitch_deg" in use.nominal:
            notes.append(f"calibration: {use.source}: {HORIZON_NOTE}")
        for line in notes:
            if line not in said:
                said.add(line)
                say(line)
    return used


def _video_fps(files: list[InputFile], selection: VideoSelection) -> float:
    """The output video's frame rate: the first input video's or bag's, divided by --every (images: 10)."""
    every = selection.every

    for f in files:
        if f.live is not None:  # the rate of the frames taken, not of the camera
            return max(1.0, f.live.fps * f.live.taken / max(1, f.live.decoded))
        if f.kind == "video":
            return probe_video(f.path).fps / every
        if f.kind == "bag":
            rate = probe_bag(f.path, selection.topic, selection.info_topic).rate
            return (rate or 10.0) / every
    return 10.0
