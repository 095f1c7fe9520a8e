"""A depth network's sigmoid output as disparity and depth (Monodepth2's convention).

Torch-free so that the pipeline and the command line read network outputs without loading
torch; the same arithmetic works on numpy arrays and on tensors.
"""

from __future__ import annotations

__all__ = ["MIN_DEPTH", "MAX_DEPTH", "disp_to_depth"]

#: Monodepth2's disparity range: depth in [0.1, 100] network units.
MIN_DEPTH = 0.1
MAX_DEPTH = 100.0


def disp_to_depth(disp, min_depth: float = MIN_DEPTH, max_depth: float = MAX_DEPTH):
    """Sigmoid output -> (scaled disparity, depth): 1/max + (1/min - 1/max) * disp, and its inverse.

    ``disp``: any shape, in [0, 1]; the depth is in network units (relative, not metres).
    Works on tensors and numpy arrays alike.
    """
    min_disp = 1.0 / max_depth
    max_disp = 1.0 / min_depth
    scaled = min_disp + (max_disp - min_disp) * disp
    return scaled, 1.0 / scaled
