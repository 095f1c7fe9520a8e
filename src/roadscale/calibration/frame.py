"""What a scaling method may look at for one frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Frame"]


@dataclass(frozen=True)
class Frame:
    """One frame's inputs to a scaling method.

    Attributes:
        depth: (h, w) predicted relative depth (camera Z, unknown unit).
        K: (3, 3) pixel intrinsics of ``depth``'s grid (needed by road methods).
        road_mask: (h, w) bool road pixels on ``depth``'s grid (road methods).
        gt_depth: (H, W) ground-truth depth in metres, 0 = none (GT methods
            and evaluation); may have another size than ``depth``.
        name: an identifier for reports.
    """

    depth: np.ndarray
    K: np.ndarray | None = None
    road_mask: np.ndarray | None = None
    gt_depth: np.ndarray | None = None
    name: str = ""
