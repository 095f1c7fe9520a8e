"""The one list of network architectures: names, how to build them, how to recognise their weights."""

from __future__ import annotations

import os

from torch import nn

from ..errors import CheckpointError
from .monodepth2 import DepthDecoder, PoseDecoder, ResnetEncoder
from .rtmonodepth import RTMonoDepthSDecoder, RTMonoDepthSEncoder

__all__ = [
    "ARCHITECTURES",
    "RESNET_DEPTHS",
    "build_depth_networks",
    "build_pose_networks",
    "detect_architecture",
]

#: The ResNet depths Monodepth2's encoders come in (torchvision's names).
RESNET_DEPTHS = (18, 34, 50, 101, 152)
#: Every depth architecture roadscale builds and loads.
ARCHITECTURES = (*(f"resnet{d}" for d in RESNET_DEPTHS), "rtmonodepth-s")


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
    if arch in ARCHITECTURES and arch.startswith("resnet"):
        encoder = ResnetEncoder(int(arch[6:]))
        return encoder, DepthDecoder(encoder.num_ch_enc)
    raise CheckpointError(f"unknown architecture {arch!r}; choose one of {', '.join(ARCHITECTURES)}")


def build_pose_networks(num_layers: int = 18) -> tuple[ResnetEncoder, PoseDecoder]:
    """A fresh (pose encoder, pose decoder) pair: a 6-channel ResNet for a frame pair."""
    if num_layers not in RESNET_DEPTHS:
        raise CheckpointError(
            f"a pose ResNet has {'/'.join(map(str, RESNET_DEPTHS))} layers, not {num_layers}"
        )
    encoder = ResnetEncoder(num_layers, num_input_images=2)
    return encoder, PoseDecoder(encoder.num_ch_enc, num_input_features=1, num_frames_to_predict_for=2)
