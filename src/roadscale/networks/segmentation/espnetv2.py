"""ESPNetv2 for semantic segmentation (Mehta et al. 2019), as released in EdgeNets.

Written from the published architecture so that EdgeNets' Cityscapes
checkpoint (``espnetv2_s_2.0_city_1024x512.pth``, 20 classes, road = 0) loads
with every key and shape matching: an EESP encoder (levels 1-4, 1/16
resolution) and a bottom-up decoder of efficient pyramid pooling blocks
merged with the encoder's levels 3, 2, 1, output at 1/2 resolution and
interpolated to the input size. Input sides must be multiples of 16.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from ...errors import InputError

__all__ = ["ESPNetv2Segmentation", "ESPNETV2_CHANNELS"]

#: Channels of levels 1-5 (and the classifier) per width scale s.
ESPNETV2_CHANNELS = {
    0.5: (16, 32, 64, 128, 256, 1024),
    1.0: (32, 64, 128, 256, 512, 1024),
    1.25: (32, 80, 160, 320, 640, 1024),
    1.5: (32, 96, 192, 384, 768, 1024),
    2.0: (32, 128, 256, 512, 1024, 1280),
}
_REPEATS = (0, 3, 7, 3)
_RECEPTIVE_LIMIT = (13, 11, 9, 7, 5)
_BRANCHES = 4
_REINFORCEMENT_CHANNELS = 3
# EESP branch kernel size (as a receptive field) -> dilation of its 3x3 depth-wise conv.
_DILATION_OF = {3: 1, 5: 2, 7: 3, 9: 4, 11: 5, 13: 6, 15: 7, 17: 8}


class _ConvBNPReLU(nn.Module):
    # The encoder's CBR: keys conv / bn / act.
    def __init__(self, nin, nout, k, stride=1, groups=1):
        super().__init__()
        self.conv = nn.Conv2d(nin, nout, k, stride=stride, padding=(k - 1) // 2, bias=False, groups=groups)
        self.bn = nn.BatchNorm2d(nout)
        self.act = nn.PReLU(nout)

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class _ConvBN(nn.Module):
    def __init__(self, nin, nout, k, stride=1, groups=1):
        super().__init__()
        self.conv = nn.Conv2d(nin, nout, k, stride=stride, padding=(k - 1) // 2, bias=False, groups=groups)
        self.bn = nn.BatchNorm2d(nout)

    def forward(self, x):
        return self.bn(self.conv(x))


class _BNPReLU(nn.Module):
    def __init__(self, n):
        super().__init__()
        self.bn = nn.BatchNorm2d(n)
        self.act = nn.PReLU(n)

    def forward(self, x):
        return self.act(self.bn(x))


class _DilatedConv(nn.Module):
    def __init__(self, nin, nout, k, stride=1, d=1, groups=1):
        super().__init__()
        self.conv = nn.Conv2d(
            nin, nout, k, stride=stride, padding=(k - 1) // 2 * d, bias=False, dilation=d, groups=groups
        )

    def forward(self, x):
        return self.conv(x)


class EESP(nn.Module):
    """Extremely efficient spatial pyramid: reduce (group 1x1), split into k dilated depth-wise
    branches summed hierarchically, merge (group 1x1), residual when shapes allow."""

    def __init__(self, nin, nout, stride=1, k=4, r_lim=7, down_method="esp"):
        super().__init__()
        self.stride = stride
        n = nout // k
        if n * k != nout:
            raise InputError(f"EESP output channels {nout} must be divisible by {k} branches")
        self.proj_1x1 = _ConvBNPReLU(nin, n, 1, groups=k)
        k_sizes = sorted((3 + 2 * i) if (3 + 2 * i) <= r_lim else 3 for i in range(k))
        self.spp_dw = nn.ModuleList(
            _DilatedConv(n, n, 3, stride=stride, groups=n, d=_DILATION_OF[s]) for s in k_sizes
        )
        self.conv_1x1_exp = _ConvBN(nout, nout, 1, groups=k)
        self.br_after_cat = _BNPReLU(nout)
        self.module_act = nn.PReLU(nout)
        self.down_avg = down_method == "avg"

    def forward(self, x):
        reduced = self.proj_1x1(x)
        outputs = [self.spp_dw[0](reduced)]
        for branch in self.spp_dw[1:]:
            outputs.append(branch(reduced) + outputs[-1])
        expanded = self.conv_1x1_exp(self.br_after_cat(torch.cat(outputs, 1)))
        if self.stride == 2 and self.down_avg:
            return expanded
        if expanded.shape == x.shape:
            expanded = expanded + x
        return self.module_act(expanded)


class _DownSampler(nn.Module):
    """Stride-2 EESP beside average pooling, plus a shortcut from the (pooled) input image."""

    def __init__(self, nin, nout, k=4, r_lim=9, reinforce=True):
        super().__init__()
        self.eesp = EESP(nin, nout - nin, stride=2, k=k, r_lim=r_lim, down_method="avg")
        self.avg = nn.AvgPool2d(kernel_size=3, padding=1, stride=2)
        if reinforce:
            c = _REINFORCEMENT_CHANNELS
            self.inp_reinf = nn.Sequential(_ConvBNPReLU(c, c, 3), _ConvBN(c, nout, 1))
        self.act = nn.PReLU(nout)

    def forward(self, x, image=None):
        avg = self.avg(x)
        out = torch.cat([avg, self.eesp(x)], 1)
        if image is not None:
            while image.shape[2] != avg.shape[2]:
                image = F.avg_pool2d(image, kernel_size=3, padding=1, stride=2)
            out = out + self.inp_reinf(image)
        return self.act(out)


class _CBR(nn.Module):
    # The decoder's CBR: one Sequential called cbr (conv, bn, prelu).
    def __init__(self, nin, nout, k, stride=1, groups=1):
        super().__init__()
        self.cbr = nn.Sequential(
            nn.Conv2d(nin, nout, k, stride=stride, padding=(k - 1) // 2, bias=False, groups=groups),
            nn.BatchNorm2d(nout),
            nn.PReLU(nout),
        )

    def forward(self, x):
        return self.cbr(x)


class _BR(nn.Module):
    def __init__(self, n):
        super().__init__()
        self.br = nn.Sequential(nn.BatchNorm2d(n), nn.PReLU(n))

    def forward(self, x):
        return self.br(x)


class _Shuffle(nn.Module):
    def __init__(self, groups):
        super().__init__()
        self.groups = groups

    def forward(self, x):
        b, c, h, w = x.shape
        return x.view(b, self.groups, c // self.groups, h, w).transpose(1, 2).reshape(b, c, h, w)


class _EfficientPyrPool(nn.Module):
    """Project, filter at 5 scales (2, 1.5, 1, 0.5, 0.1) with depth-wise 3x3 convs, merge."""

    def __init__(self, nin, proj, nout, scales=(2.0, 1.5, 1.0, 0.5, 0.1), last_layer_br=True):
        super().__init__()
        self.scales = sorted(scales, reverse=True)
        self.projection_layer = _CBR(nin, proj, 1)
        self.stages = nn.ModuleList(
            nn.Conv2d(proj, proj, 3, padding=1, bias=False, groups=proj) for _ in self.scales
        )
        n = proj * len(self.scales)
        self.merge_layer = nn.Sequential(
            _BR(n),
            _Shuffle(len(self.scales)),
            _CBR(n, proj, 3, groups=proj),
            nn.Conv2d(proj, nout, 1, bias=not last_layer_br),
        )
        self.last_layer_br = last_layer_br
        if last_layer_br:
            self.br = _BR(nout)

    def forward(self, x):
        x = self.projection_layer(x)
        h, w = x.shape[2:]
        branches = []
        for scale, stage in zip(self.scales, self.stages, strict=True):
            hs, ws = max(int(math.ceil(h * scale)), 5), max(int(math.ceil(w * scale)), 5)
            if scale < 1.0:
                y = F.adaptive_avg_pool2d(x, (hs, ws))
                y = F.interpolate(stage(y), (h, w), mode="bilinear", align_corners=True)
            elif scale > 1.0:
                y = F.interpolate(x, (hs, ws), mode="bilinear", align_corners=True)
                y = F.adaptive_avg_pool2d(stage(y), (h, w))
            else:
                y = stage(x)
            branches.append(y)
        out = self.merge_layer(torch.cat(branches, 1))
        return self.br(out) if self.last_layer_br else out


class _EfficientPWConv(nn.Module):
    """Group 3x3 CBR from nin to nout, gated per channel by a global-pooled sigmoid."""

    def __init__(self, nin, nout):
        super().__init__()
        self.wt_layer = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(nin, nout, 1, bias=False), nn.Sigmoid()
        )
        self.expansion_layer = _CBR(nin, nout, 3, groups=math.gcd(nin, nout))

    def forward(self, x):
        return self.expansion_layer(x) * self.wt_layer(x)


class _EESPNetBase(nn.Module):
    # ESPNetv2's encoder levels 1-4 (the classifier's level 5 is not part of the segmenter).
    def __init__(self, s: float):
        super().__init__()
        ch = ESPNETV2_CHANNELS[s]
        k, r = _BRANCHES, _RECEPTIVE_LIMIT
        self.level1 = _ConvBNPReLU(3, ch[0], 3, stride=2)
        self.level2_0 = _DownSampler(ch[0], ch[1], k=k, r_lim=r[0])
        self.level3_0 = _DownSampler(ch[1], ch[2], k=k, r_lim=r[1])
        self.level3 = nn.ModuleList(EESP(ch[2], ch[2], k=k, r_lim=r[2]) for _ in range(_REPEATS[1]))
        self.level4_0 = _DownSampler(ch[2], ch[3], k=k, r_lim=r[2])
        self.level4 = nn.ModuleList(EESP(ch[3], ch[3], k=k, r_lim=r[3]) for _ in range(_REPEATS[2]))
        self.config = ch


class ESPNetv2Segmentation(nn.Module):
    """ESPNetv2 segmenter: (B, 3, H, W) normalised RGB -> (B, classes, H, W) logits.

    Cityscapes decoder widths (16 base planes): 64, 48, 32, classes.
    """

    def __init__(self, s: float = 2.0, classes: int = 20, base_dec_planes: int = 16):
        super().__init__()
        if s not in ESPNETV2_CHANNELS:
            raise InputError(f"ESPNetv2 width scale must be one of {sorted(ESPNETV2_CHANNELS)}, got {s}")
        self.base_net = _EESPNetBase(s)
        ch = self.base_net.config
        dec = [4 * base_dec_planes, 3 * base_dec_planes, 2 * base_dec_planes, classes]
        proj = min(classes // 2, base_dec_planes)
        self.bu_dec_l1 = _EfficientPyrPool(ch[3], proj, dec[0])
        self.bu_dec_l2 = _EfficientPyrPool(dec[0], proj, dec[1])
        self.bu_dec_l3 = _EfficientPyrPool(dec[1], proj, dec[2])
        self.bu_dec_l4 = _EfficientPyrPool(dec[2], proj, dec[3], last_layer_br=False)
        self.merge_enc_dec_l2 = _EfficientPWConv(ch[2], dec[0])
        self.merge_enc_dec_l3 = _EfficientPWConv(ch[1], dec[1])
        self.merge_enc_dec_l4 = _EfficientPWConv(ch[0], dec[2])
        self.bu_br_l2 = nn.Sequential(nn.BatchNorm2d(dec[0]), nn.PReLU(dec[0]))
        self.bu_br_l3 = nn.Sequential(nn.BatchNorm2d(dec[1]), nn.PReLU(dec[1]))
        self.bu_br_l4 = nn.Sequential(nn.BatchNorm2d(dec[2]), nn.PReLU(dec[2]))

    @staticmethod
    def _up(x):
        return F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[2:]
        b = self.base_net
        l1 = b.level1(x)
        l2 = b.level2_0(l1, x)
        l3 = b.level3_0(l2, x)
        for layer in b.level3:
            l3 = layer(l3)
        l4 = b.level4_0(l3, x)
        for layer in b.level4:
            l4 = layer(l4)
        out = self.bu_dec_l1(l4)
        out = self.bu_dec_l2(self.bu_br_l2(self._up(out) + self.merge_enc_dec_l2(l3)))
        out = self.bu_dec_l3(self.bu_br_l3(self._up(out) + self.merge_enc_dec_l3(l2)))
        out = self.bu_dec_l4(self.bu_br_l4(self._up(out) + self.merge_enc_dec_l4(l1)))
        return F.interpolate(out, size=size, mode="bilinear", align_corners=True)
