"""One ``predict`` job as a value: everything a process (or a Ray worker) needs to run it.

``PredictJob`` holds the options (paths and numbers only, so it pickles to another machine);
``run_job`` does the work for a list of inputs into one run folder: the cameras, the models on
their backend, the pipelined chain (``runs.predict.run_predict``), the metric-depth video. The
command line validates the options, builds a job and calls ``run_job`` (or ``runs.distributed``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..io.paths import file_sha256, files_sha256, road_spec_fingerprint
from ..io.run_folder import RunFolder
from .cameras import CameraChooser
from .inputs import InputFile, VideoSelection, check_inputs, estimate_frames, iter_frames
from .predict import PREDICT_OUTPUTS, PredictOptions, PredictOutputs, run_predict, write_video

__all__ = ["PredictJob", "auto_framing_note", "run_job"]


@dataclass(frozen=True)
class PredictJob:
    """The options of a predict run (README, "Command line"), validated by the caller.

    Attributes:
        depth_model: a checkpoint folder or an official release's name.
        road_source: ``ground`` or ``KIND[:PATH[@HxW]]``.
        camera_file, intrinsics, kitti_calib: the run's camera (one of them, or none when every
            input has its own camera file); ``intrinsics`` as fx, fy, cx, cy.
        overrides: camera_height / pitch_deg / roll_deg / bonnet_row from the command line (None:
            the file's).
        interval_floor: the scale intervals' floor (None: the depth network's measured one,
            ``calibration.floors``).
    """

    depth_model: str
    road_source: str = "ground"
    arch: str | None = None
    camera_file: str | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    kitti_calib: tuple[str, int] | None = None
    overrides: dict = field(default_factory=dict)
    framing: str = "auto"
    options: PredictOptions = PredictOptions()
    selection: VideoSelection = VideoSelection()
    device: str = "auto"
    backend: str = "auto"
    interval_floor: float | None = None

    def chooser(self) -> CameraChooser:
        import numpy as np

        K = None
        if self.intrinsics is not None:
            fx, fy, cx, cy = self.intrinsics
            K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        calib = (Path(self.kitti_calib[0]), self.kitti_calib[1]) if self.kitti_calib else None
        return CameraChooser(
            Path(self.camera_file) if self.camera_file else None, K, calib, dict(self.overrides)
        )

    def settings(self) -> dict:
        """What the run folder's manifest records (``--resume`` refuses other values)."""
        from ..networks.downloads import depth_model_identity, resolve_depth_model

        release = depth_model_identity(self.depth_model)
        folder = None if release else resolve_depth_model(self.depth_model, fetch=False)  # or shipped
        return {
            "depth_model": release or files_sha256(Path(folder) / n for n in ("encoder.pth", "depth.pth")),
            "arch": self.arch,
            "road_source": road_spec_fingerprint(self.road_source),
            "camera_file": file_sha256(self.camera_file) if self.camera_file else None,
            "camera_height": self.overrides.get("camera_height"),
            "pitch_deg": self.overrides.get("pitch_deg"),
            "roll_deg": self.overrides.get("roll_deg"),
            "framing": self.framing,
            "video": {
                "every": self.selection.every,
                "start": self.selection.start,
                "end": self.selection.end,
            },
            "device": self.device,
            "backend": self.backend,
            "interval_floor": self.interval_floor,
            **self.options.settings(),
            # only when given: manifests written before the option existed still resume
            **({"bonnet_row": self.overrides["bonnet_row"]} if self.overrides.get("bonnet_row") else {}),
        }  # cameras are in each frame's key; --temporal only adds columns, recomputed from the rows


def _device(name: str) -> str:
    import torch

    from ..errors import InputError

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InputError("--device cuda: no CUDA device is available here")
    return name


def auto_framing_note(framing) -> str:
    """What ``--framing auto`` chose, for the log."""
    return f"framing: {framing.mode} (auto, for a {framing.grid[1]}-pixel-wide network; --framing to choose)"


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
    progress: Callable | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> PredictOutputs:
    """Run ``job`` on ``files`` into the run folder ``out``; the rows, and how many frames were computed.

    ``names``: the inputs' output names (default: from their paths; a distributed run passes the
    names the whole input list gives). ``sizes``: ``check_inputs(files)`` when the caller has it.
    """
    sizes = sizes if sizes is not None else check_inputs(files, job.selection.end)
    chooser = job.chooser()
    cameras = {f.path: chooser(f.path, sizes[f.path]) for f in files}  # every camera checked up front
    run = RunFolder(out, "predict", job.settings(), PREDICT_OUTPUTS, overwrite=overwrite, resume=resume,
                    inputs=[f.path for f in files])  # fmt: skip
    run.check()  # before any model loads

    from ..calibration.floors import resolve_interval
    from ..camera import Framing
    from ..networks import load_depth_model
    from ..networks.backends import available_backends, check_backend, compile_depth_model
    from ..networks.downloads import resolve_depth_model
    from ..pipeline import MetricDepthPipeline
    from ..road_sources import road_source_from_spec

    device = _device(job.device)
    runtime = check_backend(job.backend, device)
    # ESPNetv2's shape-dependent resizing defeats the ONNX exporter: OpenVINO runs it instead.
    road_runtime = (
        runtime if runtime != "onnx" else ("openvino" if "openvino" in available_backends() else "torch")
    )
    folder = resolve_depth_model(job.depth_model, "--depth-model", fetch=True, say=say)
    model = compile_depth_model(load_depth_model(folder, arch=job.arch, device=device), runtime)
    road = road_source_from_spec(job.road_source, 1.65, device, say=say, backend=road_runtime)
    chosen = " (auto: the fastest installed on CPU)" if job.backend == "auto" and device == "cpu" else ""
    road_note = f"; road model on {road_runtime}" if job.road_source.partition(":")[0] == "espnetv2" else ""
    say(f"backend: depth network on {runtime}{chosen}{road_note}")
    floor, jitter, note = resolve_interval(folder, job.interval_floor)
    say(note)
    framing = Framing((model.height, model.width), job.framing)
    if job.framing == "auto":
        say(auto_framing_note(framing))
    pipelines: dict = {}

    def pipeline_for(camera):
        if camera not in pipelines:
            pipelines[camera] = MetricDepthPipeline(model, road, camera, framing, interval_floor=floor)
        return pipelines[camera]

    items = iter_frames(files, lambda path, size: cameras[path], sizes, job.selection, names=names)
    with run:
        total = estimate_frames(files, job.selection)
        options = replace(job.options, fused_jitter=jitter)
        result = run_predict(items, run, pipeline_for, options, progress, total)
        if video_out is not None:
            write_video(run.path, result.rows, video_out, _video_fps(files, job.selection.every))
    return result


def _video_fps(files: list[InputFile], every: int) -> float:
    """The output video's frame rate: the first input video's, divided by --every (images: 10)."""
    from ..io.video import probe_video

    for f in files:
        if f.kind == "video":
            return probe_video(f.path).fps / every
    return 10.0
