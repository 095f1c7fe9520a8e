"""How far a camera, as the network is shown it, is from the camera the network was trained on.

Every depth network here trained on KITTI's camera (or the synthetic world's copy of it): 1.65 m
above the road, level, Monodepth2's K (``framing.MONODEPTH2_FOCAL``). A network reads its
training camera's geometry into its depth (docs/cameras.md measured each of these), so a camera
far from it gets worse metres, and a run should say so once, with what was measured:

| difference | reported beyond | measured (docs/cameras.md, synthetic world) |
| --- | --- | --- |
| height | +-10% of 1.65 m | at 1.30 m: GT-median Abs Rel 0.163 -> 0.297 |
| mounting | 2 deg of pitch or roll | pitched 3 deg down: ours 1.084x the GT-median row |
| horizon on the grid | 1 deg from the training images' | 2.9 deg above: our metres 21% off |
| focal on the grid | 0.8-1.25x the training focal | a lens cropped at 1.8x: GT-median 0.284 |
| image on the grid | under 60% of its columns or rows | the rest is black, never road |

The same distances widen the interval (``DomainGap.interval_widening``): the road scale of a camera
far from the training camera is off by a bias the road points cannot see, so the floor that holds
90% on the training camera no longer does (benchmarks/interval_domain.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..nominal import NOMINAL_CAMERA_HEIGHT
from .framing import FramedView
from .model import Camera

__all__ = ["DomainGap", "domain_gap", "TRAINING_HEIGHT"]

#: The camera height every network here trained at (KITTI's; the synthetic world's 1.65 m +- 4 cm).
TRAINING_HEIGHT = NOMINAL_CAMERA_HEIGHT
_HEIGHT_TOLERANCE = 0.10
_MOUNTING_TOLERANCE_DEG = 2.0
_HORIZON_TOLERANCE_DEG = 1.0
_FOCAL_RANGE = (0.8, 1.25)
_MIN_GRID_FILL = 0.6
#: How far each distance goes before it adds one floor to the interval, in quadrature
#: (``DomainGap.interval_widening``). Measured with ``benchmarks/interval_domain.py``: the synthetic
#: KITTI-like camera changed one way at a time on the same two held-out drives, the shipped network
#: in crop, the floor each needed for 90% coverage against the LiDAR (docs/cameras.md):
#: - height, |log(h / 1.65)|: 1.30 / 1.45 / 1.85 / 2.00 m needed 0.116 / 0.085 / 0.063 / 0.088
#:   against the training camera's 0.056: 0.11-0.22 a floor, 0.13 taken;
#: - the horizon's angle from the training images' on the grid, beyond 1 deg (up to 1.4 deg none
#:   was needed: 0.032-0.056): 1.6 / 2.9 / 4.3 deg needed 0.122 / 0.193 / 0.342, 0.31-0.58 deg a
#:   floor, 0.45 taken;
#: - roll: 3 / 6 deg needed 0.126 / 0.144, 1.5-2.5 deg a floor, 1.7 taken;
#: - focal on the grid, |log| beyond 1.25x: 1.66x needed 0.093, 1.38x none (0.049).
_WIDENING_HEIGHT_LOG = 0.13
_WIDENING_HORIZON_DEG = 0.45
_WIDENING_ROLL_DEG = 1.7
_WIDENING_FOCAL_LOG = 0.21


@dataclass(frozen=True)
class DomainGap:
    """The ways a camera differs from the network's training camera, each a sentence with what
    was measured there (empty: it is close enough), and the distances themselves."""

    differences: tuple[str, ...]
    #: How much of the network's grid the image fills (the smaller of its rows' and columns' share).
    grid_fill: float = 1.0
    #: log(camera height / the training height).
    height_log_ratio: float = 0.0
    #: Degrees the horizon sits above (+) or below (-) the training images' horizon on the grid.
    horizon_offset_deg: float = 0.0
    #: The camera's roll to its road, degrees.
    roll_deg: float = 0.0
    #: The grid's focal length over the training focal length.
    focal_ratio: float = 1.0

    @property
    def interval_widening(self) -> float:
        """The factor on the interval floor for this camera, 1 on the training camera.

        The floor is measured on the training camera's full field of view; each distance adds in
        quadrature, in units of the distance that adds one floor (``_WIDENING_*``, measured in the
        synthetic world), and an image that fills less of the grid widens it by 1 / sqrt(fill) (on
        KITTI frames cut to narrower lenses the 90% interval held the LiDAR's scale on 100% of
        frames down to 54% of the grid's columns and on 74% at 40%: benchmarks/real_framing.py).
        """
        horizon = max(abs(self.horizon_offset_deg) - _HORIZON_TOLERANCE_DEG, 0.0)
        focal = max(abs(math.log(self.focal_ratio)) - math.log(_FOCAL_RANGE[1]), 0.0)
        terms = (
            self.height_log_ratio / _WIDENING_HEIGHT_LOG,
            horizon / _WIDENING_HORIZON_DEG,
            self.roll_deg / _WIDENING_ROLL_DEG,
            focal / _WIDENING_FOCAL_LOG,
        )
        return math.sqrt(1.0 / max(self.grid_fill, 1e-3) + sum(t * t for t in terms))

    @property
    def far(self) -> bool:
        return bool(self.differences)

    def warning(self, name: str) -> str:
        """One line for the run's log."""
        return (
            f"warning: {name} is far from the camera the depth network was trained on, so expect worse "
            f"metres: {'; '.join(self.differences)} (docs/cameras.md)"
        )


def domain_gap(camera: Camera, view: FramedView) -> DomainGap:
    """How ``camera`` (the input's, undistorted), framed as ``view``, differs from the training camera
    (its horizon measured from ``view.training_horizon``)."""
    found = []
    ratio = camera.camera_height / TRAINING_HEIGHT
    if abs(ratio - 1.0) > _HEIGHT_TOLERANCE:
        found.append(
            f"it is {camera.camera_height:g} m above the road, the network learnt {TRAINING_HEIGHT:g} m (a "
            "camera at 1.30 m nearly doubled the synthetic network's own error, 0.163 -> 0.297 Abs Rel)"
        )
    mounting = max(abs(camera.pitch_deg), abs(camera.roll_deg))
    if mounting > _MOUNTING_TOLERANCE_DEG:
        found.append(
            f"it is mounted {mounting:g} deg off level, the network learnt a level camera (3 deg down: our "
            "Abs Rel 1.084x the LiDAR-scaled one's)"
        )
    h, w = view.grid
    grid_camera = view.camera
    reference = view.training_horizon * h
    horizon = math.degrees(math.atan((reference - grid_camera.horizon_row()) / grid_camera.fy))
    if abs(horizon) > _HORIZON_TOLERANCE_DEG:
        where = "above" if horizon > 0 else "below"
        found.append(
            f"its horizon sits {abs(horizon):.1f} deg {where} the training images' on the network's grid "
            "(2.9 deg above on a KITTI-like frame pitched 1.5 deg down, where the framing cannot move it: "
            "our metres 21% off)"
        )
    focal = view.focal_ratio
    low, high = _FOCAL_RANGE
    if not low <= focal <= high:
        found.append(
            f"the network sees it at {focal:.2f}x its training focal length (a lens cropped at 1.8x: the "
            "synthetic network's error 0.284 Abs Rel against 0.163 on its own camera)"
        )
    r0, r1, c0, c1 = view.grid_part
    fill = min((r1 - r0) / h, (c1 - c0) / w)
    if fill < _MIN_GRID_FILL:
        found.append(
            f"the image fills only {c1 - c0} of the network's {w} columns and {r1 - r0} of its {h} rows "
            "(the rest is black, which it never saw)"
        )
    return DomainGap(
        tuple(found), min(1.0, fill), math.log(ratio), horizon, float(camera.roll_deg), float(focal)
    )
