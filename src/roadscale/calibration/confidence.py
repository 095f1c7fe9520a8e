"""How sure a frame's road scale is: a block-jackknife interval over the road points.

A network's depth errors on the road are correlated in space (a whole stretch of road
comes out too near or too far), so resampling single points would give intervals far too
narrow. Here the inlier road points are split into a grid of image blocks (rows x
columns, by quantiles, so the blocks hold similar counts) and whole blocks are left out
in turn (a delete-one-block jackknife); each replicate refits the plane by total least
squares from the blocks' summed moments (microseconds a replicate), and the spread of
the replicates' offsets gives the interval, carried to the scale (scale = h / d).

What it does not see: an error common to every road block (the network's unit on the
road against the rest of the image, a wrong camera height). ``docs/evaluation.md`` reports
the measured coverage of the GT-median scale.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np

__all__ = ["scale_interval", "block_ids"]


def block_ids(rows: np.ndarray, cols: np.ndarray, grid: tuple[int, int] = (4, 4)) -> np.ndarray:
    """(N,) block index of each pixel: a grid of ``grid`` (rows, cols) cells at the quantiles."""
    ids = np.zeros(len(rows), dtype=np.int64)
    for values, count, stride in ((rows, grid[0], grid[1]), (cols, grid[1], 1)):
        if len(values) == 0:
            continue
        kth = [len(values) * q // count for q in range(1, count)]
        edges = np.partition(values, kth)[kth]  # the quantiles, without a full sort
        ids += np.searchsorted(edges, values, side="right") * stride
    return ids


def _plane_offsets(n: np.ndarray, sums: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """(R,) total-least-squares offsets |n . mean| of R replicates given their summed moments."""
    mean = sums / n[:, None]
    cov = moments / n[:, None, None] - mean[:, :, None] * mean[:, None, :]
    _, vectors = np.linalg.eigh(cov)
    normal = vectors[:, :, 0]
    return np.abs(np.sum(normal * mean, axis=1))


def scale_interval(
    points: np.ndarray,
    blocks: np.ndarray,
    scale: float,
    level: float = 0.9,
    floor: float = 0.0,
) -> tuple[float, float]:
    """(low, high) ``level`` interval of ``scale`` from a delete-one-block jackknife of the offset.

    Each replicate leaves one block of road pixels out and refits the plane by total least
    squares from the other blocks' summed moments; the jackknife's standard error of log d
    gives the interval ``scale * exp(-+ z se)`` (z the normal quantile of ``level``).
    Deterministic: no random resampling.

    Args:
        points: (N, 3) the inlier road points the plane was fitted to (any unit).
        blocks: (N,) their block ids (``block_ids``).
        scale: the frame's scale (h / d of the robust fit).
        level: the interval's coverage, e.g. 0.9.
        floor: a log-scale standard deviation added in quadrature, for the error the road points
            cannot see (the network's unit on the road against the rest of the frame).

    Returns:
        (low, high) around ``scale``; (nan, nan) with fewer than 4 non-empty blocks.
    """
    present = np.bincount(blocks)
    k = int(np.count_nonzero(present))
    if k < 4 or not np.isfinite(scale):
        return float("nan"), float("nan")
    inverse = (np.cumsum(present > 0) - 1)[blocks]  # block ids 0..k-1 of the non-empty blocks
    count = present[present > 0].astype(np.float64)
    sums = np.stack([np.bincount(inverse, points[:, i], minlength=k) for i in range(3)], axis=1)
    moments = np.empty((k, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            moments[:, i, j] = moments[:, j, i] = np.bincount(
                inverse, points[:, i] * points[:, j], minlength=k
            )
    # Leave-one-out totals: everything minus block b.
    offsets = _plane_offsets(count.sum() - count, sums.sum(0) - sums, moments.sum(0) - moments)
    logs = np.log(offsets)
    se = float(np.sqrt((k - 1) / k * np.sum((logs - logs.mean()) ** 2) + floor**2))
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    return float(scale * np.exp(-z * se)), float(scale * np.exp(z * se))
