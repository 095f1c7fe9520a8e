"""``roadscale adapt``: fine-tune a depth network on the user's own drives, in the framing ``predict``
uses for their camera, with the Monodepth2 recipe (``training.Trainer``) and, optionally, the road
as a metre stick.

The run folder ``OUT`` becomes a checkpoint folder (``encoder.pth``, ``depth.pth``, the pose
network's ``pose_encoder.pth`` and ``pose.pth``) that ``predict``, ``evaluate`` and ``export-onnx``
take as they are, with ``adapted.json``: what it was adapted on (inputs by SHA-256, the camera,
the steps, the losses, the road scale's spread before and after). Its work lies in
``OUT/work/``: the prepared frames (``frames/``, made once) and the training run (``train/``,
checkpointed every epoch): ``--resume`` continues an interrupted run, and, every step seeded by
its number, ends where an uninterrupted one would.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import write_json
from ..kitti import KittiFrames, read_split_file
from ..pipeline import MetricDepthPipeline
from ..runs.cameras import CameraChooser
from ..runs.inputs import InputFile, VideoSelection, estimate_frames, input_sha256, iter_frames
from ..runs.stack import StackSpec, build_stack
from .frames import MIN_MOTION, TrainingFrames, prepare_frames, remove_partial

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = [
    "AdaptSpec",
    "AdaptResult",
    "run_adapt",
    "has_pose_network",
    "check_pose_network",
    "RECORD",
    "DEFAULT_MINUTES",
]

#: The record of an adapted checkpoint folder.
RECORD = "adapted.json"
#: The default budget: with the frames' preparation, a 10-minute drive within the hour on a
#: 2-core CPU (benchmarks/adapt.py).
DEFAULT_MINUTES = 40.0
#: Targets sampled from all drives together, by default.
DEFAULT_SAMPLES = 1000
#: A fresh pose network's initial forward motion, network units a frame (the shipped run's).
POSE_INIT_FORWARD = 0.05
#: The road term's weight by default (0: the recipe alone).
DEFAULT_ROAD_WEIGHT = 0.1


def percent(value: float) -> str:
    """A spread as a percentage, "n/a" where there is none."""
    return f"{value:.1%}" if math.isfinite(value) else "n/a"


def has_pose_network(folder: Path) -> bool:
    return (folder / "pose_encoder.pth").is_file() and (folder / "pose.pth").is_file()


def check_pose_network(folder: Path, pose_warmup: int) -> None:
    """A checkpoint without a pose network adapts only with a pose warm-up."""
    if not has_pose_network(folder) and pose_warmup == 0:
        raise InputError(
            f"{folder}: the checkpoint has no pose network (pose_encoder.pth, pose.pth); give "
            "--pose-warmup N (e.g. 300) to train one first with the depth network frozen"
        )


@dataclass(frozen=True)
class AdaptSpec:
    """The options of an adapt run (validated by the caller).

    Attributes:
        files: the drives (videos, image folders' images, bags) of one camera.
        chooser: their camera.
        stack: the depth network (a checkpoint folder), the road source and the framing.
        selection: which frames of a video or bag (every Nth, a span).
        steps, minutes: the budget (0: no limit by that measure; one of them must limit).
        batch_size, learning_rate, seed: the recipe's.
        pose_warmup: steps at the start in which only the pose network learns (the depth
            network frozen): needed when the checkpoint ships no pose network.
        road_weight: the road term's weight (0: off): holds each target's road plane at the drive's
            median road offset, so the road scale stays one scale across the drive.
        max_samples, min_motion: the targets (``adapt.frames.prepare_frames``).
        device: "auto", "cpu" or "cuda".
    """

    files: tuple[InputFile, ...]
    chooser: CameraChooser
    stack: StackSpec
    selection: VideoSelection = VideoSelection()
    steps: int = 0
    minutes: float = DEFAULT_MINUTES
    batch_size: int = 4
    learning_rate: float = 5e-5
    seed: int = 0
    pose_warmup: int = 0
    road_weight: float = DEFAULT_ROAD_WEIGHT
    max_samples: int = DEFAULT_SAMPLES
    min_motion: float = MIN_MOTION
    device: str = "auto"

    def frames_key(self, sizes: dict) -> dict:
        """What the prepared frames depend on (a resumed run reuses them only when it is the same)."""
        return {
            "inputs": [[str(f.path), input_sha256(f.path)] for f in self.files],
            "stack": self.stack.settings(),
            "selection": asdict(self.selection),
            "max_samples": self.max_samples,
            "min_motion": self.min_motion,
            "cameras": [self.chooser(f.path, sizes[f.path]).as_dict() for f in self.files],
        }


@dataclass
class AdaptResult:
    """What an adapt run did (``adapted.json`` holds it too)."""

    folder: Path
    frames: TrainingFrames
    steps: int
    last: dict = field(default_factory=dict)
    spread_before: float = math.nan
    spread_after: float = math.nan


def run_adapt(
    spec: AdaptSpec,
    out: Path,
    sizes: dict,
    resume: bool = False,
    say: Callable[[str], None] = lambda text: None,
    progress: Callable | None = None,
) -> AdaptResult:
    """Prepare the frames, fine-tune, and write ``out`` as a checkpoint folder with its record."""
    from ..networks.downloads import resolve_depth_model

    source = resolve_depth_model(spec.stack.depth_model, "--depth-model", fetch=True)
    assert source is not None  # fetch=True: a release downloads or raises
    check_pose_network(source, spec.pose_warmup)
    work = out / "work"
    created = [p for p in (out, work) if not p.exists()]
    work.mkdir(parents=True, exist_ok=True)
    try:
        stack = build_stack(spec.stack, say=say)
        frames = _frames(spec, stack, work, sizes, resume, say, progress)
    except BaseException:
        for folder in reversed(created):  # a run that wrote nothing leaves nothing
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()
        raise
    say(
        f"{frames.samples} training targets from {frames.frames} frames of {len(frames.drives)} drive(s) "
        f"({frames.still} left out: the car did not move); road scale spread {percent(frames.scale_spread)}"
    )
    config = _train_config(spec, source, stack.model, frames, work)
    from ..training import Trainer

    trainer = Trainer(config, resume=resume)
    last = trainer.train()
    model = trainer.depth_model()
    spread_after = _spread(model, frames, stack)
    _write_checkpoint(out, trainer, spec, frames, last, spread_after, source, sizes)
    return AdaptResult(out, frames, trainer.step, last, frames.scale_spread, spread_after)


def _frames(spec: AdaptSpec, stack, work: Path, sizes: dict, resume: bool, say, progress) -> TrainingFrames:
    """The prepared frames: made now, or (``resume``) the earlier run's when made from the same."""
    folder, record = work / "frames", work / "frames.json"
    key = spec.frames_key(sizes)
    if resume and record.is_file():
        saved = json.loads(record.read_text())
        if saved.get("key") == key:
            fields = {k: saved["frames"][k] for k in ("samples", "still", "frames", "scales", "drives")}
            frames = TrainingFrames(folder, folder / "train_files.txt", **fields)
            first = spec.files[0].path
            frames.camera = stack.pipeline_for(spec.chooser(first, sizes[first])).view.camera
            say(f"reusing the prepared frames in {folder}")
            return frames
        raise InputError(f"{work}: its frames were prepared from other inputs or options; start a new --out")
    expected = estimate_frames(list(spec.files), spec.selection)
    # Targets spread over the drives; a drive whose length its container does not say is read
    # from its start until max_samples.
    drives = len({f.path.parent if f.kind == "image" else f.path for f in spec.files})
    stride = max(1, math.ceil((expected - 2 * drives) / spec.max_samples)) if expected else 1
    items = iter_frames(list(spec.files), spec.chooser, sizes, spec.selection)
    partial = work / "frames.partial"
    remove_partial(partial)
    try:
        bar = progress(expected, "frames") if progress else None
        frames = prepare_frames(
            items,
            stack.pipeline_for,
            partial,
            stride,
            spec.max_samples,
            spec.min_motion,
            bar.update if bar else None,
        )
        if bar:
            bar.close()
    except BaseException:
        remove_partial(partial)
        raise
    remove_partial(folder)
    partial.rename(folder)
    frames.root, frames.split = folder, folder / "train_files.txt"
    write_json(record, {"key": key, "frames": frames.as_dict()})
    return frames


def _train_config(spec: AdaptSpec, source: Path, model, frames: TrainingFrames, work: Path):
    from ..training import TrainConfig

    road_weight = spec.road_weight if math.isfinite(frames.road_offset) else 0.0
    return TrainConfig(
        data_path=str(frames.root),
        split=str(frames.split),
        out=str(work / "train"),
        arch=model.arch,
        height=model.height,
        width=model.width,
        batch_size=min(spec.batch_size, frames.samples),
        learning_rate=spec.learning_rate,
        num_epochs=100000,  # the budget ends the run
        max_steps=spec.steps,
        max_minutes=spec.minutes,
        seed=spec.seed,
        device=spec.device,
        framing="squash",  # the frames are stored on the network's grid already
        init_depth=str(source),
        init_pose=str(source) if has_pose_network(source) else "",
        # A fresh pose network starts driving forward: from Monodepth2's init it falls into the
        # sideways-motion solution in which the road has one depth across rows (docs/training.md).
        pose_init_forward=0.0 if has_pose_network(source) else POSE_INIT_FORWARD,
        freeze_depth_steps=spec.pose_warmup,
        road_weight=road_weight,
        road_offset=frames.road_offset if road_weight else 0.0,
        seeded_steps=True,
        keep_last_only=True,
        scheduler_step_size=100000,
        log_frequency=10,
    )


def _spread(model, frames: TrainingFrames, stack, most: int = 200) -> float:
    """The road scale's spread (IQR / median) of up to ``most`` targets under ``model``."""
    assert frames.camera is not None  # set by prepare_frames, and by a resumed run's record
    pipeline = MetricDepthPipeline(model.eval(), stack.road, frames.camera, "squash", calibration="scale")
    entries = read_split_file(frames.split)
    data = KittiFrames(entries[:: max(1, len(entries) // most)], raw_root=frames.root)
    scales = []
    for i in range(len(data)):
        calibration = pipeline.run([data.image(i)])[0].calibration
        scales.append(float(calibration.scale) if calibration.ok else math.nan)
    finite = [s for s in scales if math.isfinite(s)]
    if len(finite) < 4:
        return math.nan
    q1, median, q3 = np.percentile(finite, [25, 50, 75])
    return float((q3 - q1) / median)


def _write_checkpoint(
    out: Path, trainer, spec: AdaptSpec, frames, last: dict, spread_after: float, source, sizes: dict
) -> None:
    from ..networks import save_depth_model, save_pose_model
    from ..networks.models import PoseModel

    system = trainer.system
    save_depth_model(out, trainer.depth_model())
    save_pose_model(out, PoseModel(system.pose_encoder, system.pose_decoder))
    record = {
        "adapted_from": str(source),
        "inputs": [{"path": str(f.path), "sha256": input_sha256(f.path)} for f in spec.files],
        "camera": spec.chooser(spec.files[0].path, sizes[spec.files[0].path]).as_dict(),
        "network_camera": frames.camera.as_dict() if frames.camera else None,
        "steps": trainer.step,
        "epochs": trainer.epoch,
        "last": {k: v for k, v in last.items() if k != "val_abs_rel"},
        "road_weight": trainer.config.road_weight,
        "road_offset": trainer.config.road_offset,
        "pose_warmup": spec.pose_warmup,
        "frames": {k: v for k, v in frames.as_dict().items() if k != "scales"},
        "road_scale_spread": {"before": frames.scale_spread, "after": spread_after},
    }
    write_json(out / RECORD, record)
