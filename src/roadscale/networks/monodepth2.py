"""Monodepth2's networks (Godard et al. 2019): ResNet encoder, depth decoder, pose decoder.

Module and parameter names follow the official code, so that the official
``encoder.pth`` / ``depth.pth`` / ``pose_encoder.pth`` / ``pose.pth`` load as
they are: the encoder wraps a torchvision-named ResNet as ``encoder``; the
decoders keep their convolutions in a ModuleList called ``decoder`` / ``net``.
"""

from __future__ import annotations

import torch
from torch import nn

from .layers import Conv3x3, ConvBlock, upsample
from .resnet import resnet

__all__ = ["ResnetEncoder", "DepthDecoder", "PoseDecoder"]


class ResnetEncoder(nn.Module):
    """ResNet features at 1/2, 1/4, 1/8, 1/16, 1/32 of the input.

    Input: (B, 3 * num_input_images, H, W) RGB in [0, 1], normalised inside as
    (x - 0.45) / 0.225. Output: a list of five feature maps with
    ``num_ch_enc`` channels (64, 64, 128, 256, 512 for ResNet-18/34, x4 after
    the first for ResNet-50 and deeper).
    """

    def __init__(self, num_layers: int = 18, num_input_images: int = 1):
        super().__init__()
        self.num_layers = num_layers
        self.num_input_images = num_input_images
        self.encoder = resnet(num_layers, in_channels=3 * num_input_images)
        expansion = 4 if num_layers > 34 else 1
        self.num_ch_enc = [64, 64 * expansion, 128 * expansion, 256 * expansion, 512 * expansion]

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        e = self.encoder
        x = e.relu(e.bn1(e.conv1((image - 0.45) / 0.225)))
        features = [x]
        features.append(e.layer1(e.maxpool(x)))
        features.append(e.layer2(features[-1]))
        features.append(e.layer3(features[-1]))
        features.append(e.layer4(features[-1]))
        return features


class DepthDecoder(nn.Module):
    """U-Net decoder with skip connections: sigmoid disparity at scales 0-3 (full to 1/8 resolution).

    ``decoder`` holds, in order, upconv(4, 0), upconv(4, 1), ..., upconv(0, 1)
    (ConvBlocks, decoder channels 256, 128, 64, 32, 16), then the disparity
    heads (Conv3x3) for each scale.
    """

    def __init__(self, num_ch_enc, scales=range(4), num_output_channels: int = 1, use_skips: bool = True):
        super().__init__()
        self.scales = list(scales)
        self.use_skips = use_skips
        self.num_ch_enc = list(num_ch_enc)
        self.num_ch_dec = [16, 32, 64, 128, 256]
        modules = []
        for i in range(4, -1, -1):
            ch_in = self.num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            modules.append(ConvBlock(ch_in, self.num_ch_dec[i]))
            ch_in = self.num_ch_dec[i] + (self.num_ch_enc[i - 1] if use_skips and i > 0 else 0)
            modules.append(ConvBlock(ch_in, self.num_ch_dec[i]))
        for s in self.scales:
            modules.append(Conv3x3(self.num_ch_dec[s], num_output_channels))
        self.decoder = nn.ModuleList(modules)
        self.sigmoid = nn.Sigmoid()

    def forward(self, features: list[torch.Tensor]) -> dict[int, torch.Tensor]:
        """Returns {scale: (B, 1, H / 2^scale, W / 2^scale) disparity in (0, 1)}."""
        outputs = {}
        x = features[-1]
        heads = {s: self.decoder[10 + j] for j, s in enumerate(self.scales)}
        for step, i in enumerate(range(4, -1, -1)):
            x = upsample(self.decoder[2 * step](x))
            if self.use_skips and i > 0:
                x = torch.cat([x, features[i - 1]], 1)
            x = self.decoder[2 * step + 1](x)
            if i in heads:
                outputs[i] = self.sigmoid(heads[i](x))
        return outputs


class PoseDecoder(nn.Module):
    """Relative pose from encoder features: 0.01 * (axis-angle, translation) per predicted frame.

    ``net`` holds squeeze (1x1), pose_0, pose_1 (3x3) and pose_2 (1x1, 6 per frame).
    """

    def __init__(
        self, num_ch_enc, num_input_features: int = 1, num_frames_to_predict_for: int = 1, stride: int = 1
    ):
        super().__init__()
        self.num_input_features = num_input_features
        self.num_frames_to_predict_for = num_frames_to_predict_for
        self.net = nn.ModuleList([
            nn.Conv2d(num_ch_enc[-1], 256, 1),
            nn.Conv2d(num_input_features * 256, 256, 3, stride, 1),
            nn.Conv2d(256, 256, 3, stride, 1),
            nn.Conv2d(256, 6 * num_frames_to_predict_for, 1),
        ])  # fmt: skip
        self.relu = nn.ReLU()

    def forward(self, features: list[list[torch.Tensor]]) -> tuple[torch.Tensor, torch.Tensor]:
        """``features``: one encoder output per input; returns (B, F, 1, 3) axis-angle and translation."""
        out = torch.cat([self.relu(self.net[0](f[-1])) for f in features], 1)
        for i in (1, 2, 3):
            out = self.net[i](out)
            if i != 3:
                out = self.relu(out)
        out = 0.01 * out.mean(3).mean(2).view(-1, self.num_frames_to_predict_for, 1, 6)
        return out[..., :3], out[..., 3:]
