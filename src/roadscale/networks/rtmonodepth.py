"""RT-MonoDepth-S (Feng et al. 2023): a small real-time network of the Monodepth2 family.

Names follow the official release so its ``encoder.pth`` / ``depth.pth`` load
as they are. Encoder: a 7x7 stride-2 conv + ReLU, then three stages of
(3x3 stride-2 conv, LeakyReLU 0.1, 3x3 conv, LeakyReLU 0.1) to 64, 128, 192
channels (1/16 resolution). Decoder (the S variant has no skips): four
(ConvBlock, x2 nearest upsampling, ConvBlock) steps to 96, 64, 32, 16
channels, sigmoid disparity heads at scales 0, 1, 2.
"""

from __future__ import annotations

import torch
from torch import nn

from .layers import upsample

__all__ = ["RTMonoDepthSEncoder", "RTMonoDepthSDecoder"]


class RTMonoDepthSEncoder(nn.Module):
    """Features at 1/2, 1/4, 1/8, 1/16 (64, 64, 128, 192 channels) of RGB in [0, 1]."""

    def __init__(self):
        super().__init__()
        self.num_ch_enc = [64, 64, 128, 192]
        self.conv1 = nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.relu = nn.ReLU(inplace=True)
        self.convs = nn.ModuleList(
            nn.Sequential(
                nn.Conv2d(ch_in, ch_out, 3, stride=2, padding=1),
                nn.LeakyReLU(0.1, inplace=True),
                nn.Conv2d(ch_out, ch_out, 3, stride=1, padding=1),
                nn.LeakyReLU(0.1, inplace=True),
            )
            for ch_in, ch_out in zip(self.num_ch_enc[:-1], self.num_ch_enc[1:], strict=True)
        )
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        x = self.relu(self.conv1((image - 0.45) / 0.225))
        features = [x]
        for stage in self.convs:
            x = stage(x)
            features.append(x)
        return features


class _ReflectConvELU(nn.Module):
    # The S decoder's ConvBlock: reflection pad, 3x3 conv, ELU (keys conv.weight / conv.bias).
    def __init__(self, ch_in: int, ch_out: int):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(ch_in, ch_out, 3)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x):
        return self.nonlin(self.conv(self.pad(x)))


class _DispHead(nn.Module):
    # A 3x3 zero-padded conv to one channel (key conv3.*); the sigmoid is applied by the decoder.
    def __init__(self, ch_in: int):
        super().__init__()
        self.conv3 = nn.Conv2d(ch_in, 1, 3, 1, 1)

    def forward(self, x):
        return self.conv3(x)


class RTMonoDepthSDecoder(nn.Module):
    """Sigmoid disparity at scales 0, 1, 2 from the 1/16 feature map."""

    def __init__(self, num_ch_enc=(64, 64, 128, 192), scales=range(3)):
        super().__init__()
        self.scales = list(scales)
        self.num_ch_dec = [16, 32, 64, 96, 192]
        modules = []
        for i in range(3, -1, -1):
            modules.append(
                _ReflectConvELU(self.num_ch_dec[i + 1] if i < 3 else num_ch_enc[-1], self.num_ch_dec[i])
            )
            modules.append(_ReflectConvELU(self.num_ch_dec[i], self.num_ch_dec[i]))
        for s in self.scales:
            modules.append(_DispHead(self.num_ch_dec[s]))
        self.decoder = nn.ModuleList(modules)
        self.sigmoid = nn.Sigmoid()

    def forward(self, features: list[torch.Tensor]) -> dict[int, torch.Tensor]:
        outputs = {}
        heads = {s: self.decoder[8 + j] for j, s in enumerate(self.scales)}
        x = features[-1]
        for step, i in enumerate(range(3, -1, -1)):
            x = upsample(self.decoder[2 * step](x))
            x = self.decoder[2 * step + 1](x)
            if i in heads:
                outputs[i] = self.sigmoid(heads[i](x))
        return outputs
