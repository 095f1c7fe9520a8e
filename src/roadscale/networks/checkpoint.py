"""Monodepth2-style checkpoint folders: read and write them, strictly and safely.

The networks are in ``models.py`` and the list of architectures in ``registry.py``.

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
from pathlib import Path

import torch
from torch import nn

from ..errors import CheckpointError
from ..io import atomic_open
from .models import DepthModel, PoseModel, new_pose_model
from .registry import ARCHITECTURES, build_depth_networks, detect_architecture

__all__ = [
    "CheckpointError",
    "DepthModel",
    "PoseModel",
    "ARCHITECTURES",
    "detect_architecture",
    "build_depth_networks",
    "new_pose_model",
    "load_depth_model",
    "load_pose_model",
    "save_depth_model",
    "save_pose_model",
    "load_state_dict_file",
    "check_state_dict",
]

EXTRA_KEYS = ("height", "width", "use_stereo")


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
