"""Procedural textures in world coordinates (so a surface looks the same from every frame)."""

from __future__ import annotations

import numpy as np

__all__ = ["value_noise", "fractal_noise"]


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    # A cheap integer hash of lattice coordinates to [0, 1).
    h = (ix.astype(np.int64) * 374761393 + iy.astype(np.int64) * 668265263 + seed * 144665) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    return ((h ^ (h >> 16)) & 0xFFFF).astype(np.float32) / 65536.0


def value_noise(u: np.ndarray, v: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth lattice noise in [0, 1) at (u, v) (lattice spacing 1), same values for the same inputs."""
    iu, iv = np.floor(u), np.floor(v)
    fu, fv = (u - iu).astype(np.float32), (v - iv).astype(np.float32)
    fu, fv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)
    iu, iv = iu.astype(np.int64), iv.astype(np.int64)
    a, b = _hash(iu, iv, seed), _hash(iu + 1, iv, seed)
    c, d = _hash(iu, iv + 1, seed), _hash(iu + 1, iv + 1, seed)
    return (a + (b - a) * fu) * (1 - fv) + (c + (d - c) * fu) * fv


def fractal_noise(u: np.ndarray, v: np.ndarray, octaves: int = 3, seed: int = 0) -> np.ndarray:
    """Sum of ``octaves`` value noises at doubling frequencies, normalised to [0, 1)."""
    total = np.zeros(np.shape(u), dtype=np.float32)
    amplitude, norm = 1.0, 0.0
    for o in range(octaves):
        scale = 2.0**o
        total += amplitude * value_noise(u * scale, v * scale, seed + 17 * o)
        norm += amplitude
        amplitude *= 0.5
    return total / norm
