"""The result every scaling method returns: a scale, or an explicit failure."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ..plane import PlaneFit

__all__ = [
    "Calibration", "CalibrationFailed", "CalibrationKind", "CALIBRATION_KINDS", "CALIBRATION_CHOICES",
    "Reason", "resolve_calibration",
]  # fmt: skip


class CalibrationKind(StrEnum):
    """What a calibration maps: the network's depth by a scale, or its inverse depth by a scale and a
    shift (``roadscale.calibration.shift``). A ``StrEnum``: the command line's and the tables' word."""

    SCALE = "scale"
    SCALE_SHIFT = "scale+shift"


#: Each kind, what it does (the command line's help and the docs read this one table).
CALIBRATION_KINDS: dict[CalibrationKind, str] = {
    CalibrationKind.SCALE: "metric depth = scale x depth (the paper)",
    CalibrationKind.SCALE_SHIFT: (
        "1 / metric depth = 1 / (scale x depth) + shift, the shift from the road's pixels and the "
        "camera's mounting pitch and roll (level unless the camera file gives them)"
    ),
}
#: What ``--calibration`` accepts: a kind, or "auto" (``resolve_calibration``).
CALIBRATION_CHOICES = ("auto", *(kind.value for kind in CalibrationKind))
#: auto: the narrowest network that gets scale + shift. Measured (docs/evaluation.md, docs/cameras.md):
#: RT-MonoDepth-S at 640x192 gains with the shift on KITTI frames and every lens cut of them in focal
#: framing (Abs Rel 0.86-0.96x the GT-median row's against 0.87-1.12x scale-only); the shipped 64x192
#: network loses on three of four synthetic cameras (its road is a few hundred grid pixels: too
#: short a lever for the shift).
SHIFT_MIN_NETWORK_WIDTH = 320


def resolve_calibration(choice: str, network_width: int) -> CalibrationKind:
    """The ``CalibrationKind`` of a ``--calibration`` choice for a network ``network_width`` pixels wide."""
    if choice == "auto":
        wide = network_width >= SHIFT_MIN_NETWORK_WIDTH
        return CalibrationKind.SCALE_SHIFT if wide else CalibrationKind.SCALE
    return CalibrationKind(choice)


class Reason(StrEnum):
    """Why a frame got no scale (``Calibration.reason``); "" when it did.

    A ``StrEnum``: each member equals its string ("too_few_points" == Reason.TOO_FEW_POINTS),
    so CSV, JSON and comparisons with plain strings are as before.
    """

    OK = ""
    TOO_FEW_POINTS = "too_few_points"
    DEGENERATE_FIT = "degenerate_fit"
    PLANE_TOO_STEEP = "plane_too_steep"
    PLANE_NOT_BELOW_CAMERA = "plane_not_below_camera"
    TOO_FEW_INLIERS = "too_few_inliers"
    ROAD_NOT_PLANAR = "road_not_planar"
    DISAGREES_WITH_FLAT_ROAD = "disagrees_with_flat_road"
    NO_GROUND_TRUTH = "no_ground_truth"
    NO_ROAD_MASK = "no_road_mask"
    NOT_FITTED = "not_fitted"
    NO_LIDAR = "no_lidar"
    BLANK_IMAGE = "blank_image"


class CalibrationFailed(RuntimeError):
    """Raised when a failed calibration's scale is used as if it were good."""


@dataclass(frozen=True)
class Calibration:
    """Scale of one frame's relative depth, with the road plane behind it when there is one.

    Attributes:
        scale: s with metric depth = s * relative depth; NaN when ``ok`` is False.
        ok: whether the frame could be calibrated.
        reason: "" when ok, else one of ``Reason``'s values.
        method: the scaling method ("road", "gt_median", ...).
        plane: the fitted road plane in the *relative* units of the input
            depth (None for methods without a plane, or when no fit was possible).
        pitch_deg, roll_deg: camera orientation to that plane (see
            ``roadscale.geometry.orientation`` for the signs); NaN without a plane.
        num_points: road points the plane was fitted to (0 without a plane).
        inlier_ratio: share of them the robust fit kept (NaN without a plane).
        camera_height: h in metres that the scale maps the plane to (NaN if unused).
        scale_low, scale_high: the scale's confidence interval (``RoadCalibrator.interval_level``,
            90% by default; a jackknife over blocks of road points, see
            ``roadscale.calibration.confidence``); NaN where the method gives none.
        kind: what was fitted (``CalibrationKind``): "scale", or "scale+shift" with ``shift``.
        shift: metric inverse-depth shift in 1/m (0 for a scale): ``1 / z = 1 / (scale d) + shift``.
        shift_std: the shift's standard error from the road pixels (NaN without a shift).
    """

    scale: float
    ok: bool
    method: str
    reason: str = Reason.OK
    plane: PlaneFit | None = field(default=None, repr=False)
    pitch_deg: float = math.nan
    roll_deg: float = math.nan
    num_points: int = 0
    inlier_ratio: float = math.nan
    camera_height: float = math.nan
    scale_low: float = math.nan
    scale_high: float = math.nan
    kind: str = CalibrationKind.SCALE
    shift: float = 0.0
    shift_std: float = math.nan

    @classmethod
    def failed(cls, method: str, reason: str, **extra) -> Calibration:
        return cls(scale=math.nan, ok=False, method=method, reason=reason, **extra)

    @property
    def metric_plane(self) -> PlaneFit | None:
        """The road plane in metres (offset = camera height when ok), or None."""
        if self.plane is None or not self.ok:
            return None
        return self.plane.scaled(self.scale)

    def metric_depth(self, depth: np.ndarray) -> np.ndarray:
        """Metres of the network's relative ``depth`` (any shape): ``scale * depth``, and with a shift
        ``1 / (1 / (scale * depth) + shift)``; NaN where that inverse depth is not positive (beyond
        the horizon: no depth). Raises CalibrationFailed on a failed frame."""
        scaled = self._checked_scale() * np.asarray(depth, dtype=np.float64)
        if self.shift == 0.0:
            return scaled
        with np.errstate(divide="ignore", invalid="ignore"):
            return self._depth_of_inverse(1.0 / scaled + self.shift)

    def metric_depth_of_inverse(self, relative_inverse_depth: np.ndarray) -> np.ndarray:
        """``metric_depth`` of the network's relative inverse depth (its scaled disparity, 1 / depth)."""
        scale = self._checked_scale()
        relative_inverse = np.asarray(relative_inverse_depth, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.shift == 0.0:
                return scale / relative_inverse
            return self._depth_of_inverse(relative_inverse / scale + self.shift)

    @staticmethod
    def _depth_of_inverse(inverse: np.ndarray) -> np.ndarray:
        """1 / ``inverse`` where it is positive, NaN elsewhere (called inside an errstate block)."""
        return np.where(inverse > 0, 1.0 / inverse, np.nan)

    def _checked_scale(self) -> float:
        if not self.ok:
            raise CalibrationFailed(
                f"frame has no scale ({self.method}: {self.reason}); choose a fallback scale"
            )
        return self.scale

    def as_row(self) -> dict[str, object]:
        """Flat dict for CSV/JSON (plane in relative units: normal_x/y/z, offset)."""
        row: dict[str, object] = {
            "method": self.method,
            "ok": self.ok,
            "reason": self.reason,
            "scale": self.scale,
            "pitch_deg": self.pitch_deg,
            "roll_deg": self.roll_deg,
            "num_points": self.num_points,
            "inlier_ratio": self.inlier_ratio,
            "scale_low": self.scale_low,
            "scale_high": self.scale_high,
            "calibration": str(self.kind),
            "shift": self.shift,
            "shift_std": self.shift_std,
        }
        if self.plane is not None:
            n = self.plane.normal
            row.update(normal_x=n[0], normal_y=n[1], normal_z=n[2], offset=self.plane.offset)
        else:
            row.update(normal_x=math.nan, normal_y=math.nan, normal_z=math.nan, offset=math.nan)
        return row
