"""Small layers shared by the depth networks, named as in Monodepth2 so checkpoints load."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["Conv3x3", "ConvBlock", "upsample", "disp_to_depth", "MIN_DEPTH", "MAX_DEPTH"]

#: Monodepth2's disparity range: depth in [0.1, 100] network units.
MIN_DEPTH = 0.1
MAX_DEPTH = 100.0


class Conv3x3(nn.Module):
    """Reflection (or zero) padding then a 3x3 convolution (keys ``conv.weight``, ``conv.bias``)."""

    def __init__(self, in_channels: int, out_channels: int, use_refl: bool = True):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1) if use_refl else nn.ZeroPad2d(1)
        self.conv = nn.Conv2d(int(in_channels), int(out_channels), 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    """Conv3x3 then ELU (keys ``conv.conv.weight``, ``conv.conv.bias``)."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.conv = Conv3x3(in_channels, out_channels)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.nonlin(self.conv(x))


def upsample(x: torch.Tensor) -> torch.Tensor:
    """Nearest-neighbour x2 upsampling (the decoders' only upsampling)."""
    return F.interpolate(x, scale_factor=2, mode="nearest")


def disp_to_depth(disp, min_depth: float = MIN_DEPTH, max_depth: float = MAX_DEPTH):
    """Sigmoid output -> (scaled disparity, depth): 1/max + (1/min - 1/max) * disp, and its inverse.

    Works on tensors and numpy arrays alike.
    """
    min_disp = 1.0 / max_depth
    max_disp = 1.0 / min_depth
    scaled = min_disp + (max_disp - min_disp) * disp
    return scaled, 1.0 / scaled
