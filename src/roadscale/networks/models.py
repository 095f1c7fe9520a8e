"""The networks as torch modules: a depth model and a pose model, with the inference helpers.

``DepthModel`` and ``PoseModel`` are ``nn.Module``s (``to``, ``eval``, ``state_dict``,
``model(x)``); the checkpoint files keep the official per-part layout (``checkpoint.py``).
"""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image
from torch import nn

from ..errors import InputError
from .layers import disp_to_depth
from .registry import build_pose_networks

__all__ = ["DepthModel", "PoseModel", "images_to_tensor", "new_pose_model"]


class DepthModel(nn.Module):
    """A depth encoder and decoder with the input size they were trained at.

    ``model(images)`` maps (B, 3, height, width) RGB in [0, 1] to {scale: (B, 1, h_s, w_s)
    sigmoid disparity}; ``predict_disparity`` takes uint8 images of any size;
    ``predict_depth`` converts with disp_to_depth(0.1, 100) (relative units: monocular
    models have no metric scale).

    Args:
        encoder, decoder: the two networks (``registry.build_depth_networks``).
        height, width: the training resolution, pixels.
        arch: the architecture's name (``registry.ARCHITECTURES``).
        use_stereo: the checkpoint's flag (trained with stereo pairs).
    """

    def __init__(
        self,
        encoder: nn.Module,
        decoder: nn.Module,
        height: int,
        width: int,
        arch: str,
        use_stereo: bool = False,
    ):
        super().__init__()
        self.encoder = encoder
        self.decoder = decoder
        self.height = int(height)
        self.width = int(width)
        self.arch = arch
        self.use_stereo = bool(use_stereo)
        self._runtime = None

    def set_runtime(self, runtime) -> None:
        """Run ``predict_disparity`` on ``runtime`` (``backends.BackendNetwork``: (B, 3, h, w) -> the
        scale-0 disparity (B, 1, h, w)); None: on torch. Training and ``forward`` stay on torch."""
        self._runtime = runtime

    @property
    def backend(self) -> str:
        return "torch" if self._runtime is None else self._runtime.backend

    def extra_repr(self) -> str:
        return f"arch={self.arch!r}, height={self.height}, width={self.width}, backend={self.backend!r}"

    @property
    def device(self) -> torch.device:
        return next(self.encoder.parameters()).device

    def forward(self, images: torch.Tensor) -> dict[int, torch.Tensor]:
        """(B, 3, height, width) in [0, 1] -> {scale: (B, 1, h_s, w_s) sigmoid disparity}."""
        return self.decoder(self.encoder(images))

    @torch.no_grad()
    def predict_disparity(self, images) -> np.ndarray:
        """Sigmoid disparity (B, height, width) float32 of RGB images (a tensor's own size on torch).

        ``images``: (B, H, W, 3) / (H, W, 3) uint8 arrays of any size, resized
        as Monodepth2's data loader does (PIL Lanczos on the 8-bit image; its
        evaluation numbers depend on it), or a (B, 3, height, width) float
        tensor in [0, 1] used as is.
        """
        x = images
        if isinstance(x, np.ndarray):
            x = images_to_tensor(x, (self.height, self.width))
        elif tuple(x.shape[-2:]) != (self.height, self.width):
            # The networks are fully convolutional: any multiple of 32 runs in torch (``--framing fit``);
            # an exported runtime was compiled for the training grid alone.
            if self._runtime is not None or x.shape[-1] % 32 or x.shape[-2] % 32:
                raise InputError(
                    f"tensor input must be {self.height}x{self.width} (or, on the torch backend, any "
                    f"multiple of 32), got {tuple(x.shape)} on the {self.backend} backend"
                )
        if self._runtime is not None:
            return self._runtime(x)[:, 0].float().numpy()
        x = x.to(self.device)
        return self.forward(x)[0][:, 0].float().cpu().numpy()

    def predict_depth(self, images) -> np.ndarray:
        """Relative depth (B, height, width) = 1 / scaled disparity."""
        return disp_to_depth(self.predict_disparity(images).astype(np.float64))[1]


class PoseModel(nn.Module):
    """Monodepth2's separate pose network: a 6-channel ResNet encoder and the pose decoder."""

    def __init__(self, encoder: nn.Module, decoder: nn.Module):
        super().__init__()
        self.encoder = encoder
        self.decoder = decoder

    def forward(self, pair: torch.Tensor):
        """(B, 6, H, W) two RGB frames in [0, 1] -> (axis-angle, translation), each (B, 2, 1, 3)."""
        return self.decoder([self.encoder(pair)])


def new_pose_model(num_layers: int = 18) -> PoseModel:
    """A fresh pose model (training mode, as a new ``nn.Module``)."""
    return PoseModel(*build_pose_networks(num_layers))


def images_to_tensor(images: np.ndarray, size: tuple[int, int]) -> torch.Tensor:
    """(B, H, W, 3) or (H, W, 3) uint8 RGB -> (B, 3, h, w) float in [0, 1], PIL-Lanczos resized."""
    images = np.asarray(images)
    if images.ndim == 3:
        images = images[None]
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise InputError(f"images must be uint8 (B, H, W, 3) RGB, got {images.dtype} {images.shape}")
    h, w = size
    if images.shape[1:3] != (h, w):
        images = np.stack([np.asarray(Image.fromarray(im).resize((w, h), Image.LANCZOS)) for im in images])
    images = np.ascontiguousarray(images)
    if not images.flags.writeable:  # a decoded image's buffer may be read-only; torch wants to own it
        images = images.copy()
    return torch.from_numpy(images).permute(0, 3, 1, 2).float().div_(255.0)
