"""Differentiable view synthesis for self-supervision: back-project, transform, project, sample."""

from __future__ import annotations

import torch
from torch.nn import functional as F

__all__ = ["rotation_from_axisangle", "transformation_from_parameters", "warp"]


def rotation_from_axisangle(vec: torch.Tensor) -> torch.Tensor:
    """(B, 1, 3) axis-angle -> (B, 4, 4) homogeneous rotation (Rodrigues)."""
    angle = torch.norm(vec, 2, 2, True)
    axis = vec / (angle + 1e-7)
    ca, sa = torch.cos(angle), torch.sin(angle)
    C = 1 - ca
    x, y, z = axis[..., 0].unsqueeze(1), axis[..., 1].unsqueeze(1), axis[..., 2].unsqueeze(1)
    xs, ys, zs = x * sa, y * sa, z * sa
    xC, yC, zC = x * C, y * C, z * C
    xyC, yzC, zxC = x * yC, y * zC, z * xC
    rot = torch.zeros((vec.shape[0], 4, 4), device=vec.device, dtype=vec.dtype)
    rot[:, 0, 0] = torch.squeeze(x * xC + ca)
    rot[:, 0, 1] = torch.squeeze(xyC - zs)
    rot[:, 0, 2] = torch.squeeze(zxC + ys)
    rot[:, 1, 0] = torch.squeeze(xyC + zs)
    rot[:, 1, 1] = torch.squeeze(y * yC + ca)
    rot[:, 1, 2] = torch.squeeze(yzC - xs)
    rot[:, 2, 0] = torch.squeeze(zxC - ys)
    rot[:, 2, 1] = torch.squeeze(yzC + xs)
    rot[:, 2, 2] = torch.squeeze(z * zC + ca)
    rot[:, 3, 3] = 1
    return rot


def transformation_from_parameters(axisangle, translation, invert: bool = False) -> torch.Tensor:
    """(B, 1, 3) axis-angle and translation -> (B, 4, 4) T = [R | t] (or its inverse)."""
    R = rotation_from_axisangle(axisangle)
    t = translation.reshape(-1, 3).clone()
    if invert:
        R = R.transpose(1, 2)
        t = -t
    T = torch.eye(4, device=t.device, dtype=t.dtype).repeat(t.shape[0], 1, 1)
    T[:, :3, 3] = t
    return R @ T if invert else T @ R


def warp(
    source: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, inv_K: torch.Tensor, T: torch.Tensor
) -> torch.Tensor:
    """Resample ``source`` into the target view.

    Args:
        source: (B, C, H, W) source image.
        depth: (B, 1, H, W) target depth.
        K, inv_K: (B, 4, 4) intrinsics of the (H, W) grid and their inverse.
        T: (B, 4, 4) target camera -> source camera.

    Returns:
        (B, C, H, W) the source sampled at where each target pixel lands
        (border padding outside the image, as Monodepth2).
    """
    b, _, h, w = depth.shape
    ys, xs = torch.meshgrid(
        torch.arange(h, device=depth.device, dtype=depth.dtype),
        torch.arange(w, device=depth.device, dtype=depth.dtype),
        indexing="ij",
    )
    pix = torch.stack([xs.reshape(-1), ys.reshape(-1), torch.ones(h * w, device=depth.device)], 0)
    cam = (inv_K[:, :3, :3] @ pix) * depth.reshape(b, 1, -1)
    cam = torch.cat([cam, torch.ones(b, 1, h * w, device=depth.device, dtype=depth.dtype)], 1)
    P = (K @ T)[:, :3, :]
    proj = P @ cam
    uv = proj[:, :2] / (proj[:, 2:3] + 1e-7)
    uv = uv.reshape(b, 2, h, w).permute(0, 2, 3, 1)
    grid = torch.stack([uv[..., 0] / (w - 1), uv[..., 1] / (h - 1)], -1) * 2 - 1
    return F.grid_sample(source, grid, padding_mode="border", align_corners=True)
