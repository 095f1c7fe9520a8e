"""The camera's height above the road from the vehicle's speed, with no tape measure.

Between frames t and t+1 the car drives ``D_t`` metres (speed x time) while the camera moves
``|T_t|`` in the depth network's unit (``odometry.depth_pnp_translation``), so ``s_t = D_t / |T_t|``
is the metric scale of frame t measured from the motion alone; frame t's road plane lies ``d_t``
below the camera in the same unit (its robust fit), so the camera height is ``h_t = s_t d_t``.
The estimate is the median of ``h_t`` over the pairs, its interval a percentile bootstrap of that
median (seeded). Frames that stand still (``D_t`` under ``min_distance``) say nothing and are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError

__all__ = ["HeightEstimate", "camera_height_from_motion", "with_method_error"]


@dataclass(frozen=True)
class HeightEstimate:
    """Camera height from motion.

    Attributes:
        camera_height: metres (median over the pairs used).
        low, high: its ``level`` interval, metres: the bootstrap of the median, widened by the
            method's systematic error where it was measured (``with_method_error``).
        heights: (P,) each usable pair's height, metres.
        pairs_used, pairs: pairs with a height, and all pairs.
        sampling_low, sampling_high: the bootstrap interval alone (the pairs' spread), metres.
        method_error: (most under, most over) relative error of the method the interval includes
            (``(0, 0)``: none measured, the interval is the pairs' spread only).
    """

    camera_height: float
    low: float
    high: float
    heights: np.ndarray
    pairs_used: int
    pairs: int
    sampling_low: float = float("nan")
    sampling_high: float = float("nan")
    method_error: tuple[float, float] = (0.0, 0.0)


def with_method_error(estimate: HeightEstimate, error: tuple[float, float]) -> HeightEstimate:
    """``estimate`` with its interval widened by a method's measured relative error.

    A method that measured ``h_est = h_true (1 + e)`` with ``e`` in ``error = (e_low, e_high)`` on a
    benchmark puts the true height in ``[h / (1 + e_high), h / (1 + e_low)]``; the bootstrap
    interval (sampling alone) is widened by that on each side. The bootstrap cannot see a bias that
    every pair shares (the road's curvature, the depth network's unit), so without this the truth
    fell outside the interval on five of six benchmark drives.
    """
    e_low, e_high = error
    if not (-1 < e_low <= 0 <= e_high):
        raise InputError(f"a method error range must hold 0 and lie above -1, got {error}")
    return replace(
        estimate,
        low=estimate.sampling_low / (1 + e_high),
        high=estimate.sampling_high / (1 + e_low),
        method_error=(float(e_low), float(e_high)),
    )


def camera_height_from_motion(
    distances_m,
    translations,
    plane_offsets,
    level: float = 0.9,
    min_distance: float = 0.2,
    seed: int = 0,
    resamples: int = 2000,
) -> HeightEstimate:
    """h from P frame pairs (module docstring).

    Args:
        distances_m: (P,) metres driven from frame t to t+1 (NaN: unknown).
        translations: (P,) |T_t|, the camera's motion in frame t's depth unit (NaN: no estimate).
        plane_offsets: (P,) d_t, frame t's road plane distance in the same unit (NaN: no road).
    """
    D = np.asarray(distances_m, dtype=np.float64)
    T = np.asarray(translations, dtype=np.float64)
    d = np.asarray(plane_offsets, dtype=np.float64)
    if not (D.shape == T.shape == d.shape) or D.ndim != 1:
        raise InputError(
            f"distances, translations and plane offsets must be (P,), got {D.shape}, {T.shape}, {d.shape}"
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        heights = D / T * d
    usable = np.isfinite(heights) & (D >= min_distance) & (T > 0) & (d > 0)
    if usable.sum() < 2:
        raise InputError(
            f"only {int(usable.sum())} of {len(D)} frame pairs give a height (the car must move at least "
            f"{min_distance} m between frames, and not so far that the road's texture is lost: about 1 m, "
            "with a road and a motion estimate on both)"
        )
    h = heights[usable]
    rng = np.random.default_rng(seed)
    medians = np.median(h[rng.integers(0, len(h), size=(resamples, len(h)))], axis=1)
    low, high = np.percentile(medians, [50 * (1 - level), 50 * (1 + level)])
    low, high = float(low), float(high)
    return HeightEstimate(float(np.median(h)), low, high, h, int(usable.sum()), len(D), low, high)
