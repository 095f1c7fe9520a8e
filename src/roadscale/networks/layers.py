"""Small layers shared by the depth networks, named as in Monodepth2 so checkpoints load."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from ..geometry.disparity import MAX_DEPTH, MIN_DEPTH, disp_to_depth

__all__ = ["Conv3x3", "ConvBlock", "upsample", "disp_to_depth", "MIN_DEPTH", "MAX_DEPTH"]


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
