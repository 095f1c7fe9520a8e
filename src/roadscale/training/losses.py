"""Monodepth2's self-supervised losses (Godard et al. 2019), in PyTorch.

- ``ssim_loss``: (1 - SSIM) / 2 with 3x3 box windows over reflection padding;
- ``photometric_loss``: 0.85 SSIM term + 0.15 L1, averaged over channels;
- ``min_reprojection_with_automask``: the per-pixel minimum over the warped
  sources, competing with the un-warped sources (auto-masking: pixels that
  look the same without any warp - a static camera, objects moving with it -
  pick the identity and give no gradient);
- ``smoothness_loss``: edge-aware first-order smoothness of the mean-normalised
  disparity.
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F

__all__ = [
    "SSIM_WEIGHT",
    "ssim_loss",
    "photometric_loss",
    "min_reprojection_with_automask",
    "smoothness_loss",
    "road_plane_loss",
    "MIN_ROAD_PIXELS",
]

#: Road pixels an image needs for the road term to look at it.
MIN_ROAD_PIXELS = 100

#: Weight of the SSIM term in the photometric error (the L1 term gets 1 - this).
SSIM_WEIGHT = 0.85
_C1 = 0.01**2
_C2 = 0.03**2


def ssim_loss(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, C, H, W) per-pixel (1 - SSIM) / 2 in [0, 1] (3x3 box window, reflection pad)."""
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x = F.avg_pool2d(x, 3, 1)
    mu_y = F.avg_pool2d(y, 3, 1)
    sigma_x = F.avg_pool2d(x * x, 3, 1) - mu_x * mu_x
    sigma_y = F.avg_pool2d(y * y, 3, 1) - mu_y * mu_y
    sigma_xy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    numerator = (2 * mu_x * mu_y + _C1) * (2 * sigma_xy + _C2)
    denominator = (mu_x * mu_x + mu_y * mu_y + _C1) * (sigma_x + sigma_y + _C2)
    return torch.clamp((1 - numerator / denominator) / 2, 0, 1)


def photometric_loss(
    pred: torch.Tensor, target: torch.Tensor, ssim_weight: float = SSIM_WEIGHT
) -> torch.Tensor:
    """(B, 3, H, W) images in [0, 1] -> (B, 1, H, W) reprojection error."""
    l1 = torch.abs(target - pred).mean(1, keepdim=True)
    ssim = ssim_loss(pred, target).mean(1, keepdim=True)
    return ssim_weight * ssim + (1 - ssim_weight) * l1


def min_reprojection_with_automask(
    target: torch.Tensor,
    warped: list[torch.Tensor],
    sources: list[torch.Tensor] | None,
    ssim_weight: float = SSIM_WEIGHT,
    noise: float = 1e-5,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum reprojection error, auto-masked by the identity reprojection.

    Args:
        target: (B, 3, H, W) the target frame.
        warped: the source frames warped into the target, each (B, 3, H, W).
        sources: the same source frames un-warped (None: no auto-masking).
        noise: tiny random noise added to the identity errors to break ties (as Monodepth2).

    Returns:
        (the loss averaged over pixels, a (B, 1, H, W) mask of the pixels where a
        warped source won, i.e. where the loss has a gradient).
    """
    reprojection = torch.cat([photometric_loss(w, target, ssim_weight) for w in warped], 1)
    if sources is None:
        per_pixel, _ = torch.min(reprojection, 1, keepdim=True)
        return per_pixel.mean(), torch.ones_like(per_pixel, dtype=torch.bool)
    identity = torch.cat([photometric_loss(s, target, ssim_weight) for s in sources], 1)
    identity = identity + noise * torch.randn(identity.shape, generator=generator, device=identity.device)
    combined = torch.cat([identity, reprojection], 1)
    per_pixel, index = torch.min(combined, 1, keepdim=True)
    return per_pixel.mean(), index >= identity.shape[1]


def smoothness_loss(disparity: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of (B, 1, H, W) disparity, mean-normalised, guided by (B, 3, H, W) image."""
    disp = disparity / (disparity.mean((2, 3), keepdim=True) + 1e-7)
    grad_disp_x = torch.abs(disp[:, :, :, :-1] - disp[:, :, :, 1:])
    grad_disp_y = torch.abs(disp[:, :, :-1, :] - disp[:, :, 1:, :])
    grad_img_x = torch.mean(torch.abs(image[:, :, :, :-1] - image[:, :, :, 1:]), 1, keepdim=True)
    grad_img_y = torch.mean(torch.abs(image[:, :, :-1, :] - image[:, :, 1:, :]), 1, keepdim=True)
    return (grad_disp_x * torch.exp(-grad_img_x)).mean() + (grad_disp_y * torch.exp(-grad_img_y)).mean()


def road_plane_loss(
    depth: torch.Tensor,
    inv_K: torch.Tensor,
    road: torch.Tensor,
    normal: torch.Tensor,
    offset: float,
    min_pixels: int = MIN_ROAD_PIXELS,
) -> torch.Tensor:
    """The road as a metre stick: how far each image's road plane lies from ``offset`` below the camera.

    Args:
        depth: (B, 1, H, W) depth in the network's units.
        inv_K: (B, 4, 4) inverse intrinsics of the (H, W) grid.
        road: (B, 1, H, W) road mask (> 0.5: road) inside the flat-road window.
        normal: (B, 3) the road's unit normal, pointing down, in camera coordinates.
        offset: the road plane's distance the network should give (depth units, > 0).

    Returns:
        The mean over the images with ``min_pixels`` road pixels of (log d - log offset)^2, d the
        median of n . p over the image's road points p (robust to the mask's stray pixels); 0 with
        a gradient of 0 when no image has enough road.
    """
    b, _, h, w = depth.shape
    ys, xs = torch.meshgrid(
        torch.arange(h, dtype=depth.dtype), torch.arange(w, dtype=depth.dtype), indexing="ij"
    )
    pixels = torch.stack([xs.reshape(-1), ys.reshape(-1), torch.ones(h * w, dtype=depth.dtype)]).to(
        depth.device
    )
    rays = inv_K[:, :3, :3] @ pixels  # (B, 3, H W)
    heights = (normal[:, :, None] * rays).sum(1) * depth.reshape(b, -1)
    terms = []
    for i in range(b):
        values = heights[i][road[i].reshape(-1) > 0.5]
        if values.numel() >= min_pixels:
            terms.append((torch.log(values.median().clamp_min(1e-6)) - math.log(offset)) ** 2)
    return torch.stack(terms).mean() if terms else depth.sum() * 0.0
