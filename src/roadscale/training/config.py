"""The training recipe's constants, named and defaulted as in Monodepth2's options."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..io import InputError

__all__ = ["TrainConfig"]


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

    @property
    def scales(self) -> tuple[int, ...]:
        return (0, 1, 2) if self.arch == "rtmonodepth-s" else (0, 1, 2, 3)

    def validate(self) -> TrainConfig:
        if self.height % 32 or self.width % 32:
            raise InputError(f"height and width must be multiples of 32, got {self.height}x{self.width}")
        if self.batch_size < 1 or self.num_epochs < 1:
            raise InputError("batch_size and num_epochs must be >= 1")
        if not self.data_path or not self.split:
            raise InputError("give the data root (--data-path) and the training split (--split)")
        return self

    @classmethod
    def from_json(cls, path: str | Path, **overrides) -> TrainConfig:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable JSON config ({exc})") from None
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(f"{path}: unknown config keys {', '.join(unknown)}")
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**data)

    def as_dict(self) -> dict:
        return asdict(self)
