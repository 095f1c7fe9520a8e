"""What an evaluation produced, typed: a row summary with named metrics, a frame's result, the whole.

The report, the demo and the per-frame CSV read these by attribute; the CSV's flat columns
(``FrameResult.as_row``) and the JSON's rows (``RowSummary.as_dict``) are made here, once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ..metrics import METRIC_NAMES, DepthErrors
from ..temporal import FusedScale
from .rows import ROAD

if TYPE_CHECKING:
    from .runner import EvalConfig

__all__ = ["RowSummary", "FrameResult", "EvalResult", "NO_ERRORS"]

#: The errors of a row that used no frame.
NO_ERRORS = DepthErrors(*([math.nan] * len(METRIC_NAMES)))


@dataclass(frozen=True)
class RowSummary:
    """One row of Table 1 (or one setting of an ablation).

    Attributes:
        frames_used: frames the row had a scale for (its errors are their mean).
        frames_total: frames in the evaluation.
        errors: the mean errors over the used frames (``NO_ERRORS``, all NaN, when none).
        label: how reports name the row.
        paper: the paper's seven numbers for this row (``METRIC_NAMES`` order), or None.
    """

    frames_used: int
    frames_total: int
    errors: DepthErrors = NO_ERRORS
    label: str = ""
    paper: tuple[float, ...] | None = None

    @classmethod
    def of(cls, errors: Sequence[DepthErrors | None], label: str = "", paper=None) -> RowSummary:
        """The summary of per-frame errors (None: the frame had no scale)."""
        used = [e.as_tuple() for e in errors if e is not None]
        mean = DepthErrors(*np.mean(np.array(used), axis=0).tolist()) if used else NO_ERRORS
        return cls(len(used), len(errors), mean, label, None if paper is None else tuple(paper))

    def labelled(self, label: str) -> RowSummary:
        return replace(self, label=label)

    def as_dict(self) -> dict:
        """``frames_used``, ``frames_total`` and the metrics by name (results.json's row)."""
        return {"frames_used": self.frames_used, "frames_total": self.frames_total, **self.errors.as_dict()}


@dataclass(frozen=True)
class FrameResult:
    """One frame of an evaluation, every row on it.

    Attributes:
        name, sequence: the frame and the sequence it belongs to.
        num_gt_pixels: ground-truth pixels evaluated.
        scales: reference and baseline row key -> the row's own scale (NaN where it has none).
        calibrations: road-method row key -> its calibration's fields (``Calibration.as_row``
            without ``method``; JSON's null kept as None).
        scales_used: road-method row key -> the scale its errors used (after the failure policy).
        fused: sequence row key -> the frame's fused scale and interval.
        abs_rel: row key -> the frame's Abs Rel under the row (NaN: no scale).
    """

    name: str
    sequence: str
    num_gt_pixels: int
    scales: dict[str, float] = field(default_factory=dict)
    calibrations: dict[str, dict] = field(default_factory=dict)
    scales_used: dict[str, float] = field(default_factory=dict)
    fused: dict[str, FusedScale] = field(default_factory=dict)
    abs_rel: dict[str, float] = field(default_factory=dict)

    def method_scale(self, key: str) -> float:
        """A road method's own scale on this frame, NaN where it got none."""
        calibration = self.calibrations[key]
        scale = calibration.get("scale")
        return float(scale) if calibration.get("ok") and scale is not None else math.nan

    def as_row(self) -> dict:
        """The frame's flat record (``per_frame.csv``): ``KEY_scale``, ``KEY_scale_used``, ``KEY_FIELD``
        of each method's calibration, ``KEY_scale_low/high/flag`` of the sequence rows, ``KEY_abs_rel``."""
        row: dict = {"name": self.name, "sequence": self.sequence, "num_gt_pixels": self.num_gt_pixels}
        row.update({f"{key}_scale": scale for key, scale in self.scales.items()})
        for key, calibration in self.calibrations.items():
            row[f"{key}_scale_used"] = self.scales_used[key]
            row.update({f"{key}_{name}": value for name, value in calibration.items()})
        for key, fused in self.fused.items():
            row.update(
                {
                    f"{key}_scale": fused.scale,
                    f"{key}_scale_low": fused.scale_low,
                    f"{key}_scale_high": fused.scale_high,
                    f"{key}_flag": fused.flag,
                }
            )
        row.update({f"{key}_abs_rel": value for key, value in self.abs_rel.items()})
        return row


@dataclass
class EvalResult:
    """Everything an evaluation produced.

    Attributes:
        rows: row key -> its summary (Table 1), in the declared rows' order.
        frames: one result a frame, in split order.
        ablation_distance, ablation_lateral: the road method's summary per window setting.
        failures_by_row: road-method row key -> its frames without a scale, counted by reason.
        gt_single_test_scale: the median of the per-frame GT-median scales (NaN without that row).
    """

    config: EvalConfig
    names: list[str]
    sequences: list[str]
    frames: list[FrameResult]
    rows: dict[str, RowSummary]
    ablation_distance: dict[float, RowSummary]
    ablation_lateral: dict[float, RowSummary]
    gt_single_test_scale: float = math.nan
    failures_by_row: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def failures(self) -> dict[str, int]:
        """The road method's (row ``ROAD``) failures by reason."""
        return self.failures_by_row.get(ROAD, {})

    def per_frame_rows(self) -> list[dict]:
        """``per_frame.csv``'s records, one a frame."""
        return [frame.as_row() for frame in self.frames]
