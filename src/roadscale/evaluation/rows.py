"""The rows of an evaluation, declared: a row is a name, a scaling method and a road source.

``evaluate_frames`` computes every row of a list in one pass over the frames, and
``evaluate`` and the demo differ only in the list they pass (``PAPER_ROWS``,
``DEMO_ROWS``). Adding a scaling method to both is one ``Row`` here.

Kinds of row:
- a per-frame method (``estimator`` set): its ``estimate(Frame)`` runs on every frame,
  seeing the road mask of the road source ``road`` (None: no road);
- a sequence-level scale (``fuse`` set): another row's per-frame scales fused along each
  sequence in frame order, every frame filled;
- a set-level scale (``set_scale`` set): one scale for every frame, from the config
  (``train``) or from the other rows' per-frame scales (``test``: the median GT ratio).

``kind`` places a row's columns in the per-frame table: "reference" (needs ground truth),
"baseline", or "method" (a road method: every field of its calibration is kept).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..calibration import CalibrationKind, FixedRoadPlane, GTMedianScale
from ..calibration.dnet import DNetScale
from . import paper

__all__ = ["Row", "PAPER_ROWS", "DEMO_ROWS", "ROAD", "ORACLE"]

#: The road-source names an evaluation's frames carry masks for.
ROAD = "road"
ORACLE = "oracle"


@dataclass(frozen=True)
class Row:
    """One row of Table 1.

    Attributes:
        key: the row's name in results (``results.json``'s ``table1``, per-frame columns).
        label: how reports name it.
        kind: "reference", "baseline" or "method" (see the module docstring).
        estimator: ``estimator(config)`` -> an object with ``estimate(Frame) -> Calibration``.
        road: the road source whose mask the estimator sees (``ROAD``, ``ORACLE``) or None.
        set_scale: "train" or "test" for a set-level row; "one" for the raw output.
        fill_failures: whether the config's failure policy fills this row's failed frames.
        paper: the paper's numbers for this row, or None.
        fuse: a sequence-level row: the key of the per-frame row whose scales (and intervals) it
            fuses along each sequence; ``fuse_mode`` "offline" (``temporal.smooth_scales``: every
            frame sees the whole sequence) or "online" (``temporal.ScaleTracker``: causal).
    """

    key: str
    label: str
    kind: str = "method"
    estimator: Callable | None = None
    road: str | None = ROAD
    set_scale: str | None = None
    fill_failures: bool = False
    paper: tuple | None = None
    fuse: str | None = None
    fuse_mode: str = "offline"


def _road_calibrator(config):
    return config.calibrator()


def _road_scale_shift(config):
    return config.calibrator(kind=CalibrationKind.SCALE_SHIFT)


def _fixed_plane(config):
    return FixedRoadPlane(config.camera_height, config.max_distance, config.max_lateral, config.min_points)


def _dnet(config):
    return DNetScale(camera_height=config.camera_height)


def _gt_median(config):
    return GTMedianScale(crop=config.crop)


RAW = Row("raw", paper.ROW_LABELS["raw"], "reference", set_scale="one", road=None)
GT_SINGLE_TRAIN = Row(
    "gt_single_train", paper.ROW_LABELS["gt_single_train"], "reference", set_scale="train", road=None,
    paper=paper.TABLE1["gt_single_train"],
)  # fmt: skip
GT_SINGLE_TEST = Row(
    "gt_single_test", paper.ROW_LABELS["gt_single_test"], "reference", set_scale="test", road=None,
    paper=paper.TABLE1["gt_single_test"],
)  # fmt: skip
FIXED_PLANE = Row(
    "fixed_plane", paper.ROW_LABELS["fixed_plane"], "baseline", _fixed_plane, ROAD, fill_failures=True,
    paper=paper.TABLE1["fixed_plane"],
)  # fmt: skip
ROAD_PLANE = Row(
    "road", paper.ROW_LABELS["road"], "method", _road_calibrator, ROAD, fill_failures=True,
    paper=paper.TABLE1["road"],
)  # fmt: skip
ROAD_SHIFT = Row(
    "road_scale_shift", "(d) ours, scale + shift", "method",
    _road_scale_shift, ROAD, fill_failures=True,
)  # fmt: skip
ORACLE_PLANE = Row("oracle", "(d) ours, road from an oracle", "method", _road_calibrator, ORACLE)
ROAD_SEQUENCE = Row(
    "road_sequence", "(d) ours, sequence (offline fusion of the road scales)", "method", road=ROAD,
    fuse="road",
)  # fmt: skip
ROAD_ONLINE = Row(
    "road_online", "(d) ours, sequence online (causal fusion of the road scales)", "method", road=ROAD,
    fuse="road", fuse_mode="online",
)  # fmt: skip
DNET = Row(
    "dnet", "DNet scale recovery (ground normals, median camera height; no road mask)", "method", _dnet,
    road=None, fill_failures=True,
)  # fmt: skip
GT_MEDIAN = Row(
    "gt_median", paper.ROW_LABELS["gt_median"], "reference", _gt_median, None, paper=paper.TABLE1["gt_median"]
)

#: ``roadscale evaluate``: the paper's Table 1.
PAPER_ROWS = (
    RAW,
    GT_SINGLE_TRAIN,
    GT_SINGLE_TEST,
    FIXED_PLANE,
    ROAD_PLANE,
    ROAD_SHIFT,
    ROAD_SEQUENCE,
    ROAD_ONLINE,
    DNET,
    GT_MEDIAN,
)
#: ``roadscale demo``: Table 1 with the road method on an oracle road beside it (no training set:
#: no row (a)).
_DNET_AT = PAPER_ROWS.index(DNET)
DEMO_ROWS = (
    tuple(row for row in PAPER_ROWS[:_DNET_AT] if row is not GT_SINGLE_TRAIN)
    + (ORACLE_PLANE,)
    + PAPER_ROWS[_DNET_AT:]
)
