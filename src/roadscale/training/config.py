"""The training recipe's constants, named and defaulted as in Monodepth2's options."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..errors import InputError
from ..networks.registry import ARCHITECTURES, RESNET_DEPTHS
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..validation import check_choice, check_number
from .data import TRAIN_FRAMINGS

__all__ = ["TrainConfig"]


#: (low, high, low_open) of every numeric field.
_RANGES = {
    "pose_layers": (18, 152, False), "height": (32, 4096, False), "width": (32, 8192, False),
    "min_depth": (0.0, None, True), "max_depth": (0.0, None, True), "ssim_weight": (0.0, 1.0, False),
    "disparity_smoothness": (0.0, None, False), "pose_init_forward": (-1.0, 1.0, False),
    "learning_rate": (0.0, 1.0, True), "scheduler_step_size": (1, None, False),
    "scheduler_gamma": (0.0, 1.0, True), "batch_size": (1, 4096, False), "num_epochs": (1, 100000, False),
    "max_steps": (0, None, False), "max_minutes": (0.0, None, False), "num_workers": (0, 256, False),
    "seed": (0, 2**32 - 1, False), "log_frequency": (1, None, False), "save_frequency": (1, None, False),
    "camera_height": (0.0, 100.0, True), "freeze_depth_epochs": (0, 100000, False),
    "freeze_depth_steps": (0, None, False), "road_weight": (0.0, None, False),
    "road_offset": (0.0, None, False),
}  # fmt: skip
_CHOICES = {
    "arch": ARCHITECTURES,
    "pose_layers": RESNET_DEPTHS,
    "val_crop": ("garg", ""),
    "device": ("auto", "cpu", "cuda"),
    "framing": TRAIN_FRAMINGS,
}


@dataclass
class TrainConfig:
    """Every knob of ``roadscale train``; a JSON file or command-line flags override the defaults."""

    data_path: str = ""
    split: str = ""  # split file of the training frames (Eigen-Zhou format)
    val_split: str = ""  # held-out frames for GT-median Abs Rel each epoch (optional)
    out: str = "runs/train"
    arch: str = "rtmonodepth-s"  # or resnet18 / resnet50 (depth network, from scratch)
    pose_layers: int = 18  # the separate pose ResNet's depth
    height: int = 192
    width: int = 640
    min_depth: float = 0.1
    max_depth: float = 100.0
    ssim_weight: float = 0.85
    disparity_smoothness: float = 1e-3
    automask: bool = True
    # Initial forward translation of the pose decoder (network units per frame, applied through its
    # 0.01 output scale): 0 is Monodepth2's init; a small value starts a from-scratch pose network
    # in the basin of a car driving forward instead of a sideways-motion local minimum.
    pose_init_forward: float = 0.0
    learning_rate: float = 1e-4
    scheduler_step_size: int = 15
    scheduler_gamma: float = 0.1
    batch_size: int = 12
    num_epochs: int = 20
    max_steps: int = 0  # stop after this many steps (0: no limit)
    max_minutes: float = 0.0  # stop (and save) after this much wall time (0: no limit)
    num_workers: int = 0
    seed: int = 0
    augment: bool = True
    cache_images: bool = True
    log_frequency: int = 20
    save_frequency: int = 1  # epochs
    val_crop: str = "garg"
    device: str = "auto"
    # "squash": each image resized whole (Monodepth2's); "crop": the window `predict --framing crop`
    # shows the network (the training aspect, placed by the horizon), so that drives of other
    # cameras train as they are predicted. A drive's camera: its camera.yaml, else its calibration.
    framing: str = "squash"
    camera_height: float = NOMINAL_CAMERA_HEIGHT  # for crop's placement, of drives without a camera.yaml
    # A depth checkpoint folder (encoder.pth, depth.pth; the same arch, any size) to start the
    # depth network from, e.g. to fine-tune on another camera's drives; "" trains from scratch.
    init_depth: str = ""
    freeze_depth_epochs: int = 0  # epochs at the start in which only the pose network learns
    freeze_depth_steps: int = 0  # steps at the start in which only the pose network learns
    # A pose checkpoint folder (pose_encoder.pth, pose.pth) to start the pose network from; "": fresh.
    init_pose: str = ""
    # The road term (roadscale adapt): every target's road plane held at ``road_offset`` below the
    # camera, in the network's depth units, with this weight (0: off). The data holds road masks
    # (``road_02/`` beside ``image_02/``) and the drives' camera files give the road's normal.
    road_weight: float = 0.0
    road_offset: float = 0.0
    # Seed each step's random numbers by its number: a resumed run then repeats an uninterrupted one.
    seeded_steps: bool = False
    keep_last_only: bool = False  # a new checkpoint folder replaces the run's older ones (disk)

    @property
    def scales(self) -> tuple[int, ...]:
        return (0, 1, 2) if self.arch == "rtmonodepth-s" else (0, 1, 2, 3)

    def validate(self) -> TrainConfig:
        """Check every field against its declared type and range (``_RANGES``, ``_CHOICES``)."""
        for f in fields(self):
            value = getattr(self, f.name)
            kind = f.type if isinstance(f.type, str) else f.type.__name__
            if kind == "str":
                if not isinstance(value, str):
                    raise InputError(f"config {f.name} must be text, got {value!r}")
            elif kind == "bool":
                if not isinstance(value, bool):
                    raise InputError(f"config {f.name} must be true or false, got {value!r}")
            else:
                low, high, low_open = _RANGES[f.name]
                setattr(
                    self,
                    f.name,
                    check_number(
                        f"config {f.name}", value, low, high, low_open=low_open, integer=kind == "int"
                    ),
                )
        for name, choices in _CHOICES.items():
            check_choice(f"config {name}", getattr(self, name), choices)
        if self.height % 32 or self.width % 32:
            raise InputError(f"height and width must be multiples of 32, got {self.height}x{self.width}")
        if self.min_depth >= self.max_depth:
            raise InputError(f"config min_depth {self.min_depth} must be below max_depth {self.max_depth}")
        if self.road_weight and not self.road_offset:
            raise InputError("config road_weight needs road_offset (the road plane's distance, depth units)")
        if not self.data_path or not self.split:
            raise InputError("give the data root (--data-path) and the training split (--split)")
        return self

    @classmethod
    def from_json(cls, path: str | Path, **overrides) -> TrainConfig:
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable JSON config ({exc})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: a config must be a JSON object of TrainConfig fields")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(f"{path}: unknown config keys {', '.join(unknown)}")
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**data)

    def as_dict(self) -> dict:
        return asdict(self)
