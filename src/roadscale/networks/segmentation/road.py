"""Road segmenters: a pretrained network's road class as a boolean mask at the image's size.

Every segmenter has ``road_mask(image) -> (H, W) bool`` for an (H, W, 3) uint8
RGB image, and runs at its own input resolution (an option, with a measured
default). ``load_road_model("espnetv2:PATH")`` builds one from a spec string.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ...imaging import resize_nearest
from ...io import InputError
from ..checkpoint import CheckpointError, check_state_dict, load_state_dict_file
from .espnetv2 import ESPNetv2Segmentation

__all__ = ["ESPNetv2Road", "load_road_model", "ROAD_MODEL_KINDS", "CITYSCAPES_ROAD"]

CITYSCAPES_ROAD = 0
_IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
_IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


def _check_size(size: tuple[int, int], multiple: int, name: str) -> tuple[int, int]:
    h, w = (int(v) for v in size)
    if h <= 0 or w <= 0 or h % multiple or w % multiple:
        raise InputError(f"{name} input size must be positive multiples of {multiple}, got {h}x{w}")
    return h, w


def _check_image(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got {image.dtype} {image.shape}")
    return image


class ESPNetv2Road:
    """ESPNetv2 s=2.0 trained on Cityscapes (EdgeNets), road = class 0.

    Preprocessing as EdgeNets: bilinear resize to the input size, RGB / 255,
    ImageNet mean and std. Default input 256x896 (H x W): on the shared KITTI
    frames it labels 92% of the LiDAR road pixels in the window as road with
    at most 2.1% false road on any frame, and is the fastest setting that does.
    """

    name = "espnetv2"

    def __init__(self, weights: str | os.PathLike, input_size: tuple[int, int] = (256, 896), device="cpu"):
        self.input_size = _check_size(input_size, 16, "ESPNetv2")
        state = load_state_dict_file(weights)
        self.model = ESPNetv2Segmentation(s=2.0, classes=20)
        try:
            self.model.load_state_dict(check_state_dict(state, self.model, weights))
        except RuntimeError as exc:  # pragma: no cover - check_state_dict catches mismatches first
            raise CheckpointError(f"{weights}: {exc}") from None
        self.model.to(device).eval()
        self.device = device

    def logits(self, image: np.ndarray) -> torch.Tensor:
        """(20, h, w) class scores at the network's input size."""
        image = _check_image(image)
        h, w = self.input_size
        resized = np.asarray(Image.fromarray(image).resize((w, h), Image.BILINEAR), dtype=np.float32)
        x = (resized / 255.0 - _IMAGENET_MEAN) / _IMAGENET_STD
        x = torch.from_numpy(x.transpose(2, 0, 1).copy())[None].to(self.device)
        with torch.no_grad():
            return self.model(x)[0]

    def labels(self, image: np.ndarray) -> np.ndarray:
        """(H, W) Cityscapes train ids at the image's size (nearest from the network's size)."""
        labels = self.logits(image).argmax(0).cpu().numpy().astype(np.uint8)
        return resize_nearest(labels, np.asarray(image).shape[:2])

    def road_mask(self, image: np.ndarray) -> np.ndarray:
        return self.labels(image) == CITYSCAPES_ROAD


ROAD_MODEL_KINDS = ("espnetv2",)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"road model input size must be HxW, got {text!r}") from None
    return h, w


def load_road_model(spec: str, device: str = "cpu"):
    """A road segmenter from ``KIND:PATH[@HxW]``, e.g. ``espnetv2:weights.pth@256x896``."""
    kind, _, rest = spec.partition(":")
    if not rest:
        raise InputError(
            f"road model must be KIND:PATH (KIND one of {', '.join(ROAD_MODEL_KINDS)}), got {spec!r}"
        )
    path, _, size = rest.partition("@")
    if not Path(path).exists():
        raise InputError(f"{path}: road model weights not found")
    kwargs = {"input_size": _parse_size(size)} if size else {}
    if kind == "espnetv2":
        return ESPNetv2Road(path, device=device, **kwargs)
    raise InputError(f"unknown road model kind {kind!r}; choose one of {', '.join(ROAD_MODEL_KINDS)}")
