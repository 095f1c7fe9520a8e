"""Monodepth2-style checkpoint folders: load strictly and safely, detect the architecture, save.

A folder holds ``encoder.pth`` (the encoder's state dict plus ``height``,
``width``, ``use_stereo``), ``depth.pth`` and optionally ``pose_encoder.pth``
and ``pose.pth``. Files are read with ``torch.load(weights_only=True)``, so a
downloaded checkpoint cannot run code. Loading compares keys and shapes with
the network and names exactly what is missing, unexpected or mis-shaped,
tolerating only ``num_batches_tracked`` buffers, the unused ``fc.*`` classifier
and the three extra keys.
"""

from __future__ import annotations

import os
import pickle
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from torch import nn

from ..errors import CheckpointError, InputError
from ..io import atomic_open
from .layers import disp_to_depth
from .monodepth2 import DepthDecoder, PoseDecoder, ResnetEncoder
from .rtmonodepth import RTMonoDepthSDecoder, RTMonoDepthSEncoder

__all__ = [
    "CheckpointError",
    "DepthModel",
    "PoseModel",
    "ARCHITECTURES",
    "detect_architecture",
    "load_depth_model",
    "load_pose_model",
    "save_depth_model",
    "save_pose_model",
    "load_state_dict_file",
    "check_state_dict",
    "build_depth_networks",
]

EXTRA_KEYS = ("height", "width", "use_stereo")
ARCHITECTURES = ("resnet18", "resnet34", "resnet50", "resnet101", "resnet152", "rtmonodepth-s")


def load_state_dict_file(path: str | os.PathLike) -> dict:
    """A state dict read safely (tensors and plain values only); CheckpointError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: not a loadable weights-only checkpoint ({first[:160]})") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: expected a state dict, got {type(state).__name__}")
    return state


def _tolerated(key: str) -> bool:
    return key in EXTRA_KEYS or key.endswith("num_batches_tracked") or re.match(r"(encoder\.)?fc\.", key)


def check_state_dict(state: dict, model: nn.Module, path: str | os.PathLike) -> dict:
    """The tensors of ``state`` that ``model`` needs; CheckpointError naming every mismatch."""
    expected = model.state_dict()
    given = {k: v for k, v in state.items() if torch.is_tensor(v)}
    missing = [k for k in expected if k not in given and not _tolerated(k)]
    unexpected = [k for k in given if k not in expected and not _tolerated(k)]
    wrong = [
        f"{k} {tuple(given[k].shape)} != {tuple(expected[k].shape)}"
        for k in expected
        if k in given and given[k].shape != expected[k].shape
    ]
    problems = []
    for label, items in (("missing", missing), ("unexpected", unexpected), ("wrong shape", wrong)):
        if items:
            shown = ", ".join(items[:6]) + (f" (+{len(items) - 6} more)" if len(items) > 6 else "")
            problems.append(f"{label}: {shown}")
    if problems:
        raise CheckpointError(f"{path}: does not match the network; " + "; ".join(problems))
    return {k: given[k] for k in expected if k in given}


def detect_architecture(encoder_state: dict, path: str | os.PathLike = "encoder.pth") -> str:
    """The architecture a depth encoder state dict was saved from, read from its keys."""
    keys = set(encoder_state)
    if "encoder.conv1.weight" in keys and "encoder.layer1.0.conv1.weight" in keys:
        bottleneck = "encoder.layer1.0.conv3.weight" in keys
        blocks = len({k.split(".")[2] for k in keys if k.startswith("encoder.layer3.")})
        depth = {(False, 2): 18, (False, 6): 34, (True, 6): 50, (True, 23): 101, (True, 36): 152}.get(
            (bottleneck, blocks)
        )
        if depth is None:
            raise CheckpointError(f"{path}: a ResNet with {blocks} blocks in layer3 is not a known depth")
        return f"resnet{depth}"
    if "conv1.weight" in keys and "convs.0.0.weight" in keys and "convs.2.2.weight" in keys:
        return "rtmonodepth-s"
    raise CheckpointError(
        f"{path}: unknown encoder (neither a Monodepth2 ResNet nor RT-MonoDepth-S); "
        f"first keys: {', '.join(sorted(keys)[:4])}"
    )


def build_depth_networks(arch: str) -> tuple[nn.Module, nn.Module]:
    """A fresh (encoder, decoder) pair of the named architecture."""
    if arch == "rtmonodepth-s":
        return RTMonoDepthSEncoder(), RTMonoDepthSDecoder()
    if arch.startswith("resnet") and arch[6:].isdigit():
        encoder = ResnetEncoder(int(arch[6:]))
        return encoder, DepthDecoder(encoder.num_ch_enc)
    raise CheckpointError(f"unknown architecture {arch!r}; choose one of {', '.join(ARCHITECTURES)}")


@dataclass
class DepthModel:
    """A depth encoder and decoder with the input size they were trained at.

    ``predict`` takes RGB images and returns sigmoid disparity at the model's
    resolution; ``depth`` converts it with disp_to_depth(0.1, 100) (relative
    units: monocular models have no metric scale).
    """

    encoder: nn.Module
    decoder: nn.Module
    height: int
    width: int
    arch: str
    use_stereo: bool = False

    def to(self, device) -> DepthModel:
        self.encoder.to(device)
        self.decoder.to(device)
        return self

    def eval(self) -> DepthModel:
        self.encoder.eval()
        self.decoder.eval()
        return self

    def parameters(self):
        yield from self.encoder.parameters()
        yield from self.decoder.parameters()

    @property
    def device(self) -> torch.device:
        return next(self.encoder.parameters()).device

    def forward(self, images: torch.Tensor) -> dict[int, torch.Tensor]:
        """(B, 3, height, width) in [0, 1] -> {scale: (B, 1, h_s, w_s) sigmoid disparity}."""
        return self.decoder(self.encoder(images))

    @torch.no_grad()
    def predict_disparity(self, images) -> np.ndarray:
        """Sigmoid disparity (B, height, width) float32 of RGB images.

        ``images``: (B, H, W, 3) / (H, W, 3) uint8 arrays of any size, resized
        as Monodepth2's data loader does (PIL Lanczos on the 8-bit image; its
        evaluation numbers depend on it), or a (B, 3, height, width) float
        tensor in [0, 1] used as is.
        """
        x = images
        if isinstance(x, np.ndarray):
            x = images_to_tensor(x, (self.height, self.width))
        elif tuple(x.shape[-2:]) != (self.height, self.width):
            raise InputError(f"tensor input must be {self.height}x{self.width}, got {tuple(x.shape)}")
        x = x.to(self.device)
        return self.forward(x)[0][:, 0].float().cpu().numpy()

    def predict_depth(self, images) -> np.ndarray:
        """Relative depth (B, height, width) = 1 / scaled disparity."""
        return disp_to_depth(self.predict_disparity(images).astype(np.float64))[1]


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
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float().div_(255.0)


def _read_folder(folder: Path, name: str) -> dict:
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: checkpoint folder not found")
    return load_state_dict_file(folder / name)


def load_depth_model(folder: str | os.PathLike, arch: str | None = None, device: str = "cpu") -> DepthModel:
    """Load ``encoder.pth`` + ``depth.pth`` from a Monodepth2-style folder.

    ``arch`` names the architecture; by default it is read from the encoder's keys.
    """
    folder = Path(folder)
    enc_state = _read_folder(folder, "encoder.pth")
    dec_state = _read_folder(folder, "depth.pth")
    found = detect_architecture(enc_state, folder / "encoder.pth")
    if arch is not None and arch != found:
        raise CheckpointError(f"{folder / 'encoder.pth'}: holds a {found} encoder, not {arch}")
    encoder, decoder = build_depth_networks(found)
    encoder.load_state_dict(check_state_dict(enc_state, encoder, folder / "encoder.pth"), strict=False)
    decoder.load_state_dict(check_state_dict(dec_state, decoder, folder / "depth.pth"), strict=True)
    height, width = (_resolution(enc_state, k, found, folder / "encoder.pth") for k in ("height", "width"))
    model = DepthModel(encoder, decoder, height, width, found, bool(enc_state.get("use_stereo", False)))
    return model.to(device).eval()


def _resolution(state: dict, key: str, arch: str, path: Path) -> int:
    """The training ``height`` or ``width`` stored in an encoder file, checked."""
    if key not in state:
        raise CheckpointError(f"{path}: no '{key}' entry (the training resolution)")
    value = state[key]
    if isinstance(value, torch.Tensor) and value.numel() == 1:
        value = value.item()
    multiple = 32 if arch.startswith("resnet") else 16
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise CheckpointError(f"{path}: '{key}' must be a whole number of pixels, got {value!r}")
    if not 0 < value <= 8192 or int(value) % multiple:
        raise CheckpointError(
            f"{path}: '{key}' is {value}; a {arch} network needs a positive multiple of {multiple} (<= 8192)"
        )
    return int(value)


def _save(path: Path, state: dict) -> None:
    with atomic_open(path, "wb") as f:
        torch.save(state, f)


def _stored(tensor: torch.Tensor, half: bool) -> torch.Tensor:
    tensor = tensor.detach().cpu()
    return tensor.half() if half and tensor.is_floating_point() else tensor


def save_depth_model(folder: str | os.PathLike, model: DepthModel, half: bool = False) -> None:
    """Write ``encoder.pth`` (with height, width, use_stereo) and ``depth.pth`` in the official form.

    ``half`` stores the floating-point tensors in float16 (half the size on disk; they load back
    into float32 networks, the official loader casts them the same way).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    enc = {k: _stored(v, half) for k, v in model.encoder.state_dict().items()}
    enc.update(height=model.height, width=model.width, use_stereo=model.use_stereo)
    _save(folder / "encoder.pth", enc)
    _save(folder / "depth.pth", {k: _stored(v, half) for k, v in model.decoder.state_dict().items()})


@dataclass
class PoseModel:
    """Monodepth2's separate pose network: a 6-channel ResNet encoder and the pose decoder."""

    encoder: ResnetEncoder
    decoder: PoseDecoder

    def to(self, device) -> PoseModel:
        self.encoder.to(device)
        self.decoder.to(device)
        return self

    def eval(self) -> PoseModel:
        """Inference mode (BatchNorm on its running statistics), as after loading."""
        return self.train(False)

    def train(self, mode: bool = True) -> PoseModel:
        self.encoder.train(mode)
        self.decoder.train(mode)
        return self

    def forward(self, pair: torch.Tensor):
        """(B, 6, H, W) two RGB frames in [0, 1] -> (axis-angle, translation), each (B, 1, 1, 3)."""
        return self.decoder([self.encoder(pair)])


def new_pose_model(num_layers: int = 18) -> PoseModel:
    encoder = ResnetEncoder(num_layers, num_input_images=2)
    return PoseModel(
        encoder, PoseDecoder(encoder.num_ch_enc, num_input_features=1, num_frames_to_predict_for=2)
    )


def load_pose_model(folder: str | os.PathLike, device: str = "cpu") -> PoseModel:
    """Load ``pose_encoder.pth`` + ``pose.pth`` (ResNet depth read from the keys)."""
    folder = Path(folder)
    enc_state = _read_folder(folder, "pose_encoder.pth")
    dec_state = _read_folder(folder, "pose.pth")
    arch = detect_architecture(enc_state, folder / "pose_encoder.pth")
    if not arch.startswith("resnet"):
        raise CheckpointError(f"{folder / 'pose_encoder.pth'}: a pose encoder must be a ResNet")
    model = new_pose_model(int(arch[6:]))
    model.encoder.load_state_dict(
        check_state_dict(enc_state, model.encoder, folder / "pose_encoder.pth"), strict=False
    )
    model.decoder.load_state_dict(check_state_dict(dec_state, model.decoder, folder / "pose.pth"))
    return model.to(device).eval()


def save_pose_model(folder: str | os.PathLike, model: PoseModel) -> None:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _save(folder / "pose_encoder.pth", {k: v.detach().cpu() for k, v in model.encoder.state_dict().items()})
    _save(folder / "pose.pth", {k: v.detach().cpu() for k, v in model.decoder.state_dict().items()})
