"""`roadscale demo`: the whole method on a held-out synthetic drive (or real KITTI frames), as a report."""

from .run import TABLE_ROWS, DemoOutputs, run_demo
from .sources import DEFAULT_SEED, DemoData, kitti_data, synthetic_data

__all__ = [
    "DEFAULT_SEED",
    "TABLE_ROWS",
    "DemoData",
    "DemoOutputs",
    "kitti_data",
    "run_demo",
    "synthetic_data",
]
