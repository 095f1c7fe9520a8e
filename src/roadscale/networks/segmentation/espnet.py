"""ESPNet (Mehta et al. 2018), the original efficient spatial pyramid network, as released.

Written from the published architecture so that the Cityscapes checkpoint of
the ESPNet repository (p = 2, q = 8, 20 classes, road = 0) loads with every key
and shape matching: ESPNet-C encoder (1/8 resolution) and the light
reinforcing decoder with transposed convolutions back to full resolution.
BatchNorm eps 1e-3, PReLU everywhere. Input sides must be multiples of 8.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ESPNet"]

_EPS = 1e-3


class _CBR(nn.Module):
    def __init__(self, nin, nout, k, stride=1):
        super().__init__()
        self.conv = nn.Conv2d(nin, nout, k, stride=stride, padding=(k - 1) // 2, bias=False)
        self.bn = nn.BatchNorm2d(nout, eps=_EPS)
        self.act = nn.PReLU(nout)

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class _BR(nn.Module):
    def __init__(self, n):
        super().__init__()
        self.bn = nn.BatchNorm2d(n, eps=_EPS)
        self.act = nn.PReLU(n)

    def forward(self, x):
        return self.act(self.bn(x))


class _C(nn.Module):
    def __init__(self, nin, nout, k, stride=1, d=1):
        super().__init__()
        self.conv = nn.Conv2d(nin, nout, k, stride=stride, padding=(k - 1) // 2 * d, bias=False, dilation=d)

    def forward(self, x):
        return self.conv(x)


class _ESPBranches(nn.Module):
    """Reduce to n channels, five dilated 3x3 branches (1, 2, 4, 8, 16) summed hierarchically."""

    def __init__(self, nin, nout, reduce_kernel, stride):
        super().__init__()
        n = nout // 5
        n1 = nout - 4 * n
        self.c1 = _C(nin, n, reduce_kernel, stride)
        self.d1 = _C(n, n1, 3, d=1)
        self.d2 = _C(n, n, 3, d=2)
        self.d4 = _C(n, n, 3, d=4)
        self.d8 = _C(n, n, 3, d=8)
        self.d16 = _C(n, n, 3, d=16)

    def branches(self, x):
        r = self.c1(x)
        add1 = self.d2(r)
        add2 = add1 + self.d4(r)
        add3 = add2 + self.d8(r)
        add4 = add3 + self.d16(r)
        return torch.cat([self.d1(r), add1, add2, add3, add4], 1)


class _DownSampler(_ESPBranches):
    def __init__(self, nin, nout):
        super().__init__(nin, nout, 3, 2)
        self.bn = nn.BatchNorm2d(nout, eps=_EPS)
        self.act = nn.PReLU(nout)

    def forward(self, x):
        return self.act(self.bn(self.branches(x)))


class _ESPBlock(_ESPBranches):
    def __init__(self, nin, nout, add=True):
        super().__init__(nin, nout, 1, 1)
        self.bn = _BR(nout)
        self.add = add

    def forward(self, x):
        out = self.branches(x)
        return self.bn(x + out if self.add else out)


class _InputProjection(nn.Module):
    def __init__(self, times):
        super().__init__()
        self.pool = nn.ModuleList(nn.AvgPool2d(3, stride=2, padding=1) for _ in range(times))

    def forward(self, x):
        for pool in self.pool:
            x = pool(x)
        return x


class _Encoder(nn.Module):
    def __init__(self, classes, p, q):
        super().__init__()
        self.level1 = _CBR(3, 16, 3, 2)
        self.sample1 = _InputProjection(1)
        self.sample2 = _InputProjection(2)
        self.b1 = _BR(16 + 3)
        self.level2_0 = _DownSampler(16 + 3, 64)
        self.level2 = nn.ModuleList(_ESPBlock(64, 64) for _ in range(p))
        self.b2 = _BR(128 + 3)
        self.level3_0 = _DownSampler(128 + 3, 128)
        self.level3 = nn.ModuleList(_ESPBlock(128, 128) for _ in range(q))
        self.b3 = _BR(256)
        self.classifier = _C(256, classes, 1)


class ESPNet(nn.Module):
    """(B, 3, H, W) normalised BGR / 255 -> (B, classes, H, W) scores."""

    def __init__(self, classes: int = 20, p: int = 2, q: int = 8):
        super().__init__()
        self.encoder = _Encoder(classes, p, q)
        self.level3_C = _C(128 + 3, classes, 1)
        self.br = nn.BatchNorm2d(classes, eps=_EPS)
        self.conv = _CBR(16 + classes, classes, 3)
        self.up_l3 = nn.Sequential(nn.ConvTranspose2d(classes, classes, 2, stride=2, bias=False))
        self.combine_l2_l3 = nn.Sequential(_BR(2 * classes), _ESPBlock(2 * classes, classes, add=False))
        self.up_l2 = nn.Sequential(
            nn.ConvTranspose2d(classes, classes, 2, stride=2, bias=False), _BR(classes)
        )
        self.classifier = nn.ConvTranspose2d(classes, classes, 2, stride=2, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e = self.encoder
        out0 = e.level1(x)
        out0_cat = e.b1(torch.cat([out0, e.sample1(x)], 1))
        out1_0 = e.level2_0(out0_cat)
        out1 = out1_0
        for layer in e.level2:
            out1 = layer(out1)
        out1_cat = e.b2(torch.cat([out1, out1_0, e.sample2(x)], 1))
        out2_0 = e.level3_0(out1_cat)
        out2 = out2_0
        for layer in e.level3:
            out2 = layer(out2)
        out2_cat = e.b3(torch.cat([out2_0, out2], 1))
        out2_c = self.up_l3(self.br(e.classifier(out2_cat)))
        comb = self.up_l2(self.combine_l2_l3(torch.cat([self.level3_C(out1_cat), out2_c], 1)))
        return self.classifier(self.conv(torch.cat([comb, out0], 1)))
