"""The synthetic world's appearance: procedural albedo per surface kind, one sun, a sky gradient.

Kept apart from the geometry (``world.py``): what a surface looks like never
changes where it is, so depth, labels and planes do not depend on this file.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .surfaces import Surface
from .texture import fractal_noise, value_noise

__all__ = ["SKY", "SUN", "shade", "hash01", "ShadedWorld"]

SKY = Surface.SKY  # surface code of a ray that hits nothing
SUN = np.array([0.35, -0.45, 0.82]) / np.linalg.norm([0.35, -0.45, 0.82])


class ShadedWorld(Protocol):
    """What shading needs of a world (``SynthWorld`` is one); no import of the geometry."""

    seed: int
    car_colours: np.ndarray

    def road_coords(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def ground_z(self, x, y): ...


def hash01(key: np.ndarray, salt: int) -> np.ndarray:
    """A deterministic pseudo-random value in [0, 1] per integer key."""
    h = (key * 2654435761 + salt * 40503) & 0xFFFFFFFF
    h = ((h ^ (h >> 15)) * 2246822519) & 0xFFFFFFFF
    return ((h >> 8) & 0xFFFF).astype(np.float32) / 65535.0


def shade(
    world: ShadedWorld,
    surface: np.ndarray,
    point: np.ndarray,
    normal: np.ndarray,
    extra: np.ndarray,
    d: np.ndarray,
) -> np.ndarray:
    """(N, 3) uint8 colours of N ray hits.

    Args:
        world: the world (its seed, road coordinates, ground height, car colours).
        surface: (N,) surface codes (Cityscapes train ids; ``SKY`` for no hit).
        point: (N, 3) world hit points; normal: (N, 3) unit normals there.
        extra: (N,) per-hit payload (building or car index).
        d: (N, 3) ray directions (for the sky's gradient).
    """
    n = len(surface)
    albedo = np.zeros((n, 3), dtype=np.float32)
    x, y, z = point[:, 0], point[:, 1], point[:, 2]
    finite_x, finite_y = (np.nan_to_num(v, posinf=0.0, neginf=0.0) for v in (x, y))
    s, t = world.road_coords(finite_x, finite_y)
    seed = world.seed * 7919
    road = surface == Surface.ROAD
    if road.any():
        g = (
            0.28
            + 0.16 * fractal_noise(x[road] / 0.35, y[road] / 0.35, 3, seed)
            + 0.06 * value_noise(x[road] / 0.08, y[road] / 0.08, seed + 1)
        )
        col = np.stack([g, g, g * 1.02], -1)
        tr, sr = t[road], s[road]
        white = (np.abs(np.abs(tr) - 3.5) < 0.08) | ((np.abs(tr) < 0.07) & (np.mod(sr, 9.0) < 4.5))
        col[white] = 0.85
        albedo[road] = col
    side = surface == Surface.SIDEWALK
    if side.any():
        tile = ((np.floor(s[side] / 0.6) + np.floor(t[side] / 0.6)) % 2).astype(np.float32)
        g = 0.52 + 0.06 * tile + 0.12 * fractal_noise(x[side] / 0.25, y[side] / 0.25, 2, seed + 2)
        albedo[side] = np.stack([g * 1.02, g, g * 0.95], -1)
    bld = surface == Surface.BUILDING
    if bld.any():
        sb, zb = s[bld], z[bld] - world.ground_z(x[bld], y[bld])
        key = extra[bld].astype(np.int64)
        base = np.stack([hash01(key, 1), hash01(key, 2), hash01(key, 3)], -1) * 0.45 + 0.3
        brick = 0.8 + 0.2 * fractal_noise(sb / 0.3, zb / 0.15, 2, seed + 3)
        window = (np.mod(sb, 2.4) > 0.8) & (np.mod(zb, 3.0) > 1.0) & (np.mod(zb, 3.0) < 2.4) & (zb > 1.0)
        col = base * brick[:, None]
        col[window] = col[window] * 0.25 + 0.05
        albedo[bld] = col
    car = surface == Surface.CAR
    if car.any():
        ids = extra[car].astype(int)
        colour = world.car_colours[ids]
        zc = z[car] - world.ground_z(x[car], y[car])
        shade = 0.8 + 0.2 * value_noise(x[car] / 0.2 + z[car] / 0.2, y[car] / 0.2, seed + 4)
        col = colour * shade[:, None]
        glass = zc > 1.05
        col[glass] = 0.12
        albedo[car] = col
    pole = surface == Surface.POLE
    albedo[pole] = 0.42
    veg = surface == Surface.VEGETATION
    if veg.any():
        g = fractal_noise(x[veg] / 0.3 + z[veg] / 0.3, y[veg] / 0.3, 3, seed + 5)
        trunk = (z[veg] - world.ground_z(x[veg], y[veg])) < 2.3
        col = np.stack([0.15 + 0.15 * g, 0.35 + 0.3 * g, 0.1 + 0.1 * g], -1)
        col[trunk] = np.stack([0.35 + 0.1 * g[trunk], 0.25 + 0.05 * g[trunk], 0.15 + 0.0 * g[trunk]], -1)
        albedo[veg] = col
    light = (0.5 + 0.5 * np.clip(normal @ SUN, 0.0, 1.0)).astype(np.float32)
    rgb = albedo * light[:, None]
    sky = surface == SKY
    if sky.any():
        dn = d[sky] / np.linalg.norm(d[sky], axis=1, keepdims=True)
        elev = np.clip(dn[:, 2], 0.0, 1.0).astype(np.float32)
        rgb[sky] = np.stack([0.55 - 0.25 * elev, 0.7 - 0.2 * elev, 0.95 - 0.05 * elev], -1)
    return (np.clip(rgb, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
