"""How far a camera, as the network is shown it, is from the camera the network was trained on.

Every depth network here trained on KITTI's camera (or the synthetic world's copy of it): 1.65 m
above the road, level, Monodepth2's K (``framing.MONODEPTH2_FOCAL``). A network reads its
training camera's geometry into its depth (docs/cameras.md measured each of these), so a camera
far from it gets worse metres, and a run should say so once, with what was measured:

| difference | reported beyond | measured (docs/cameras.md, synthetic world) |
| --- | --- | --- |
| height | +-10% of 1.65 m | at 1.30 m: GT-median Abs Rel 0.163 -> 0.297 |
| mounting | 2 deg of pitch or roll | pitched 3 deg down: ours 1.084x the GT-median row |
| focal on the grid | 0.8-1.25x the training focal | a lens cropped at 1.8x: GT-median 0.284 |
| image on the grid | under 60% of its columns or rows | the rest is black, never road |
"""

from __future__ import annotations

from dataclasses import dataclass

from ..nominal import NOMINAL_CAMERA_HEIGHT
from .framing import MONODEPTH2_FOCAL, FramedView
from .model import Camera

__all__ = ["DomainGap", "domain_gap", "TRAINING_HEIGHT"]

#: The camera height every network here trained at (KITTI's; the synthetic world's 1.65 m +- 4 cm).
TRAINING_HEIGHT = NOMINAL_CAMERA_HEIGHT
_HEIGHT_TOLERANCE = 0.10
_MOUNTING_TOLERANCE_DEG = 2.0
_FOCAL_RANGE = (0.8, 1.25)
_MIN_GRID_FILL = 0.6


@dataclass(frozen=True)
class DomainGap:
    """The ways a camera differs from the network's training camera, each a sentence with what
    was measured there (empty: it is close enough)."""

    differences: tuple[str, ...]
    #: How much of the network's grid the image fills (the smaller of its rows' and columns' share).
    grid_fill: float = 1.0

    @property
    def interval_widening(self) -> float:
        """The factor on the interval floor for this camera: 1 / sqrt(grid_fill). The floor is
        measured on the training camera's full field of view; on KITTI frames cut to narrower
        lenses the 90% interval held the LiDAR's scale on 100% of frames down to 54% of the grid's
        columns and on 74% at 40% (benchmarks/real_framing.py, docs/cameras.md)."""
        return 1.0 / max(self.grid_fill, 1e-3) ** 0.5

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
    """How ``camera`` (the input's, undistorted), framed as ``view``, differs from the training camera."""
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
    focal = view.camera.fx / w / MONODEPTH2_FOCAL[0]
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
    return DomainGap(tuple(found), min(1.0, fill))
