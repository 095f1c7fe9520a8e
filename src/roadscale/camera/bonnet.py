"""A band along the bottom of a drive's frames that does not move: the car's own bonnet.

A camera behind the windscreen that sees the bonnet (or the dashboard) and is not told so
(``Camera.bonnet_row``) lets the ground detector take the bonnet for road (benchmarks/bonnet.py:
our Abs Rel 1.45x the LiDAR-scaled row's). While the car drives, the near road at the bottom of
the frame changes more from frame to frame than anything else in view; the bonnet hardly at all.
``StaticBottomBand`` watches the first frames of a sequence and suggests the row where such a
band starts, so a run can say so; it never changes a result by itself.
"""

from __future__ import annotations

import numpy as np

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["StaticBottomBand"]


class StaticBottomBand:
    """Frame-to-frame change along the bottom of a sequence's frames; ``row()`` suggests a bonnet row.

    Each frame is reduced to a grey ``width``-column thumbnail; the absolute difference of
    consecutive thumbnails is averaged over each thumbnail row in each of ``blocks`` column
    blocks, and the median over the pairs kept is the sequence's motion profile. A block has a
    static band where its bottom rows all change less than ``static_fraction`` of the lower
    image's typical change (the 75th percentile over its lower 60%, where the road is).

    Args:
        min_pairs: frame pairs needed before ``row`` suggests anything.
        max_pairs: pairs kept (the first ones: the profile is settled by then).
        blocks: column blocks; a band must be in at least half of them (a bonnet spans the
            width; a dashcam's burnt-in date in one corner does not).
        min_band: the band's least height, as a fraction of the image's.
        static_fraction: what "hardly changes" means, against the lower image's change.
        width: the thumbnail's width, pixels.
    """

    def __init__(
        self,
        min_pairs: int = 5,
        max_pairs: int = 60,
        blocks: int = 8,
        min_band: float = 0.03,
        static_fraction: float = 0.2,
        width: int = 160,
    ):
        self.min_pairs, self.max_pairs, self.blocks = min_pairs, max_pairs, blocks
        self.min_band, self.static_fraction, self.width = min_band, static_fraction, width
        self._previous: np.ndarray | None = None
        self._profiles: list[np.ndarray] = []
        self._size: tuple[int, int] | None = None
        self._edges = np.linspace(0, width, blocks + 1).astype(int)  # the column blocks' bounds

    @property
    def pairs(self) -> int:
        return len(self._profiles)

    def update(self, rgb: np.ndarray) -> None:
        """Add the next (H, W, 3) uint8 frame of the sequence (frames of another size are ignored)."""
        import cv2

        if len(self._profiles) >= self.max_pairs:
            return
        H, W = rgb.shape[:2]
        if self._size is None:
            self._size = (H, W)
        elif (H, W) != self._size:
            return
        height = max(8, round(H * self.width / W))
        grey = cv2.resize(
            cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY),
            (self.width, height),
            interpolation=cv2.INTER_AREA,
        ).astype(np.float32)
        if self._previous is not None:
            change = np.abs(grey - self._previous)
            blocks = zip(self._edges[:-1], self._edges[1:], strict=True)
            self._profiles.append(np.stack([change[:, a:b].mean(axis=1) for a, b in blocks], 1))
        self._previous = grey

    def row(self) -> int | None:
        """The first full-resolution row of a static band along the bottom, or None (too few
        frames, a car standing still, or no such band)."""
        if self._size is None or len(self._profiles) < self.min_pairs:
            return None
        profile = np.median(np.stack(self._profiles), axis=0)  # (thumbnail rows, blocks)
        rows = profile.shape[0]
        reference = float(np.percentile(profile[int(0.4 * rows) :], 75))
        if reference < 1.0:  # under one grey level a frame: nothing moves (a car standing still)
            return None
        static = profile < self.static_fraction * reference
        # Per block, how many rows from the bottom up are all static.
        band = np.argmin(np.vstack([static[::-1], np.zeros((1, self.blocks), dtype=bool)]), axis=0)
        flagged = band >= max(2, int(np.ceil(self.min_band * rows)))
        if flagged.sum() * 2 < self.blocks:
            return None
        # The highest band's first row, less one thumbnail row: a curved edge may reach into the
        # row above, and a few road rows lost cost less than bonnet rows taken for road.
        top = max(rows - int(band[flagged].max()) - 1, 0)
        return int(np.floor(top * self._size[0] / rows))
