"""Self-supervised training with the Monodepth2 monocular recipe."""

from .config import TrainConfig
from .data import MonoDataset
from .losses import min_reprojection_with_automask, photometric_loss, smoothness_loss, ssim_loss
from .trainer import MonoDepthSystem, Trainer, compute_losses

__all__ = [
    "MonoDataset",
    "MonoDepthSystem",
    "TrainConfig",
    "Trainer",
    "compute_losses",
    "min_reprojection_with_automask",
    "photometric_loss",
    "smoothness_loss",
    "ssim_loss",
]
