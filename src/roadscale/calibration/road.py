"""The paper's method: scale = camera height / distance to the road plane fitted to predicted depth."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry.backproject import backproject, backproject_pixels
from ..geometry.intrinsics import MIN_FOCAL_FRACTION, as_intrinsics
from ..geometry.orientation import normal_from_pitch_roll, pitch_roll_from_normal
from ..geometry.road_prior import RoadWindow, level_road_scale
from ..nominal import (
    CAMERA_HEIGHT_RANGE,
    MOUNTING_LIMIT_DEG,
    NOMINAL_CAMERA_HEIGHT,
    ROAD_MAX_DISTANCE,
    ROAD_MAX_LATERAL,
)
from ..plane import DegenerateFitError, fit_plane
from ..validation import check_choice, check_fields
from .confidence import block_ids, scale_interval
from .floors import DEFAULT_FLOOR, MAX_FLOOR
from .frame import Frame
from .result import Calibration, CalibrationKind, Reason
from .shift import fit_scale_and_shift

__all__ = ["RoadCalibrator"]


FIT_METHODS = ("lmeds", "ransac", "lstsq")
_FIELD_RANGES = (
    ("camera_height", *CAMERA_HEIGHT_RANGE, False, False),
    ("max_distance", 0.0, None, True, False),
    ("max_lateral", 0.0, None, True, False),
    ("min_points", 3, None, False, True),
    ("max_tilt_deg", 0.0, 90.0, True, False),
    ("expected_pitch_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, False, False),
    ("expected_roll_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG, False, False),
    ("max_flat_ratio", 1.0, None, False, False),
    ("min_inlier_ratio", 0.0, 1.0, False, False),
    ("max_relative_residual", 0.0, None, True, False),
    ("num_hypotheses", 1, None, False, True),
    ("seed", 0, None, False, True),
    ("max_fit_points", 3, None, False, True),
    ("interval_level", 0.0, 1.0, False, False),
    ("interval_floor", 0.0, MAX_FLOOR, False, False),
    ("max_shift_deg", 0.0, 90.0, True, False),
)


@dataclass(frozen=True)
class RoadCalibrator:
    """Calibrate relative depth on the road plane and the known camera height (McCraith et al.).

    Road pixels are those of ``road_mask`` that have a valid depth and whose
    flat-road position (from K and h alone) has |X| < max_lateral and
    Z < max_distance; they are back-projected with the predicted depth, a
    plane n . p = d is fitted robustly, and scale = camera_height / d.

    Args:
        camera_height: h, metres from the camera centre to the road (KITTI: 1.65).
        max_distance: window depth limit Z, metres (paper: 30).
        max_lateral: window half-width |X|, metres (paper: 3).
        method: plane fit, "lmeds" (paper), "ransac" (MSAC) or "lstsq".
        min_points: fewer road points than this -> ok=False, "too_few_points".
        max_tilt_deg: plane normal further than this from the expected road
            normal -> ok=False, "plane_too_steep" (a wall, a bad mask, or a strip
            of road too short to fix the plane's tilt; a car-mounted camera is
            within a few degrees of its road).
        expected_pitch_deg, expected_roll_deg: the camera's nominal mounting
            relative to the road (0, 0 for a level camera, as KITTI's): the tilt check's
            reference, and the flat-road prior's road (the window and the level-road scale).
        max_flat_ratio: the scale may differ from the level-road scale of the
            same pixels (``FixedRoadPlane``) by at most this factor, else
            "disagrees_with_flat_road": a tilt error of a few degrees on a short
            strip of road moves the plane's distance by a factor of several.
        min_inlier_ratio: fewer inliers than this share -> "too_few_inliers".
        max_relative_residual: a robust residual scale above this fraction of
            the plane's distance -> "road_not_planar" (the points are a cloud,
            not a surface: the network's depth on the road is unusable).
        num_hypotheses: minimal samples for the robust fit.
        seed: the fit's random seed (results are deterministic for a seed).
        max_fit_points: the plane is fitted to at most this many road points,
            drawn at random (seeded) when there are more; thousands of points
            already pin a plane down far below the depth network's noise.
        interval_level: coverage of the scale's interval (``scale_low``, ``scale_high``): a
            jackknife over blocks of road pixels (``roadscale.calibration.confidence``); 0: none.
        interval_floor: log-scale standard deviation added to the jackknife's in quadrature: the
            error of the road's scale against the frame's that the road points cannot show
            (``calibration.floors.DEFAULT_FLOOR``, 0.056: measured on synthetic calibration drives
            210-219 with the shipped network for 90% coverage, ``scripts/interval_floor.py``;
            never on training or evaluation frames).
        kind: ``CalibrationKind.SCALE`` (the paper) or ``SCALE_SHIFT``: after the plane's checks,
            the scale and the network's inverse-depth shift from every road pixel of the window and
            the expected mounting (``roadscale.calibration.shift``); the interval keeps the plane's
            relative width.
        max_shift_deg: a shift that explains more tilt of the scale-only plane than this
            (``ShiftFit.horizon_tilt_deg``) is not believed: the frame keeps its scale-only
            calibration (``kind`` "scale" in the result). A car's camera is within a degree or two
            of its mounting; larger tilts are a slope ahead or a bad road mask.
    """

    camera_height: float = NOMINAL_CAMERA_HEIGHT
    max_distance: float = ROAD_MAX_DISTANCE
    max_lateral: float = ROAD_MAX_LATERAL
    method: str = "lmeds"
    min_points: int = 100
    max_tilt_deg: float = 10.0
    expected_pitch_deg: float = 0.0
    expected_roll_deg: float = 0.0
    max_flat_ratio: float = 1.5
    min_inlier_ratio: float = 0.3
    max_relative_residual: float = 0.1
    num_hypotheses: int = 200
    seed: int = 0
    max_fit_points: int = 4096
    interval_level: float = 0.9
    interval_floor: float = DEFAULT_FLOOR
    kind: CalibrationKind = CalibrationKind.SCALE
    max_shift_deg: float = 5.0
    _window: RoadWindow = field(init=False, repr=False, compare=False)

    name = "road"

    def __post_init__(self):
        # (field, low, high, low_open, integer): every field is checked here, by declaration.
        check_fields(self, _FIELD_RANGES)
        object.__setattr__(
            self,
            "_window",
            RoadWindow(
                self.camera_height,
                self.max_distance,
                self.max_lateral,
                self.expected_pitch_deg,
                self.expected_roll_deg,
            ),
        )
        check_choice("method", self.method, FIT_METHODS)
        check_choice("kind", self.kind, tuple(k.value for k in CalibrationKind))
        object.__setattr__(self, "kind", CalibrationKind(self.kind))

    @property
    def window(self) -> RoadWindow:
        """The flat-road window of this calibrator's camera height, distance and width."""
        return self._window

    def road_pixels(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(h, w) bool: the pixels the plane is fitted to (mask, valid depth, flat-road window)."""
        depth, road_mask, K = check_frame_arrays(depth, road_mask, K)
        return self.window.road_pixels(depth, road_mask, K)

    def road_points(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(N, 3) camera points of the selected road pixels, in the depth's (relative) unit."""
        depth, road_mask, K = check_frame_arrays(depth, road_mask, K)
        return backproject(depth, K, self.window.road_pixels(depth, road_mask, K))

    def calibrate(self, depth: np.ndarray, road_mask: np.ndarray, K: np.ndarray) -> Calibration:
        """Calibrate one frame.

        Args:
            depth: (h, w) predicted depth, relative unit (camera Z).
            road_mask: (h, w) bool road pixels.
            K: (3, 3) pixel intrinsics of the depth map.

        Returns:
            Calibration; ok=False with a reason when the road cannot be trusted.

        Raises:
            ValueError: shape mismatch, non-finite or malformed K, a mask that
                is not boolean-like.
        """
        depth, road_mask, K = check_frame_arrays(depth, road_mask, K)
        flat = self.window.road_indices(depth, road_mask, K)
        extra: dict[str, Any] = {"num_points": len(flat), "camera_height": float(self.camera_height)}
        if len(flat) < self.min_points:
            return Calibration.failed(self.name, Reason.TOO_FEW_POINTS, **extra)
        window = flat
        if len(flat) > self.max_fit_points:  # the seeded subset first: only its pixels are back-projected
            rng = np.random.default_rng(self.seed)
            flat = flat[np.sort(rng.choice(len(flat), self.max_fit_points, replace=False))]
        rows, cols = np.divmod(flat, depth.shape[1])
        points = backproject_pixels(depth, K, flat, checked=True)
        # The depth's unit is arbitrary (1e-30 to 1e40 are seen): fit in a unit near the points'
        # size. A power of two scales every float exactly, so the fit is the same to the bit.
        depth_median = float(np.median(points[:, 2]))  # depths are > 0: also the median of |z|
        unit = _power_of_two_unit(depth_median)
        try:
            plane = fit_plane(
                points / unit, method=self.method, rng=self.seed, num_hypotheses=self.num_hypotheses
            ).scaled(unit)
        except DegenerateFitError:
            return Calibration.failed(self.name, Reason.DEGENERATE_FIT, **extra)
        pitch, roll = pitch_roll_from_normal(plane.normal)
        extra.update(plane=plane, pitch_deg=pitch, roll_deg=roll, inlier_ratio=plane.inlier_ratio)
        if plane.offset <= 0 or not np.isfinite(plane.offset):
            return Calibration.failed(self.name, Reason.PLANE_NOT_BELOW_CAMERA, **extra)
        expected = normal_from_pitch_roll(self.expected_pitch_deg, self.expected_roll_deg)
        if np.degrees(np.arccos(np.clip(plane.normal @ expected, -1.0, 1.0))) > self.max_tilt_deg:
            return Calibration.failed(self.name, Reason.PLANE_TOO_STEEP, **extra)
        if plane.inlier_ratio < self.min_inlier_ratio:
            return Calibration.failed(self.name, Reason.TOO_FEW_INLIERS, **extra)
        if plane.residual_scale > self.max_relative_residual * plane.offset:
            return Calibration.failed(self.name, Reason.ROAD_NOT_PLANAR, **extra)
        scale = self.camera_height / plane.offset
        flat_scale = level_road_scale(
            rows,
            points[:, 2],
            K,
            self.camera_height,
            cols,
            self.expected_pitch_deg,
            self.expected_roll_deg,
            depth_median=depth_median,
        )  # the same points
        if not 1.0 / self.max_flat_ratio <= scale / flat_scale <= self.max_flat_ratio:
            return Calibration.failed(self.name, Reason.DISAGREES_WITH_FLAT_ROAD, **extra)
        if self.interval_level > 0:
            inl = plane.inlier_mask
            extra["scale_low"], extra["scale_high"] = scale_interval(
                points[inl] / unit,
                block_ids(rows[inl], cols[inl]),
                scale,
                self.interval_level,
                self.interval_floor,
            )
        if self.kind is CalibrationKind.SCALE_SHIFT:
            # Every window pixel, not the plane's subset: a seeded subset of positions changes
            # wholesale when the mask gains one pixel, and the shift fit needs no subset to be fast.
            return self._with_shift(scale, backproject_pixels(depth, K, window, checked=True), extra)
        return Calibration(scale=scale, ok=True, method=self.name, **extra)

    def _with_shift(self, plane_scale: float, points: np.ndarray, extra: dict[str, Any]) -> Calibration:
        """The scale-only calibration refined to scale + shift on the window's road ``points`` (N, 3),
        or kept when the shift is not believed."""
        expected = normal_from_pitch_roll(self.expected_pitch_deg, self.expected_roll_deg)
        fit = fit_scale_and_shift(points, expected, self.camera_height, plane_scale)
        if fit is None or abs(fit.horizon_tilt_deg) > self.max_shift_deg:
            return Calibration(scale=plane_scale, ok=True, method=self.name, **extra)
        ratio = fit.scale / plane_scale
        if "scale_low" in extra:
            extra["scale_low"] *= ratio
            extra["scale_high"] *= ratio
        return Calibration(
            scale=fit.scale,
            ok=True,
            method=self.name,
            kind=CalibrationKind.SCALE_SHIFT,
            shift=fit.shift,
            shift_std=fit.shift_std,
            **extra,
        )

    def estimate(self, frame: Frame) -> Calibration:
        """The common scaling interface (see ``roadscale.calibration.baselines``)."""
        if frame.road_mask is None or frame.K is None:
            return Calibration.failed(self.name, Reason.NO_ROAD_MASK)
        return self.calibrate(frame.depth, frame.road_mask, frame.K)


def _power_of_two_unit(size: float) -> float:
    """The power of two nearest the points' size (their median depth)."""
    if not (np.isfinite(size) and size > 0):
        return 1.0
    return float(2.0 ** np.round(np.log2(size)))


def check_frame_arrays(depth, road_mask, K):
    """(depth float, road_mask bool, K checked) of one frame, or InputError naming what is wrong."""
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise InputError(f"depth must be an (H, W) array, got shape {depth.shape}")
    if depth.size == 0:
        raise InputError("depth map is empty (0 pixels); pass the network's (H, W) output")
    if not np.issubdtype(depth.dtype, np.floating):
        depth = depth.astype(np.float64)
    road_mask = np.asarray(road_mask)
    if road_mask.shape != depth.shape:
        raise InputError(
            f"road_mask shape {road_mask.shape} does not match depth shape {depth.shape}; "
            "resize the mask to the depth map (nearest neighbour) first"
        )
    if road_mask.dtype != bool:
        if not np.issubdtype(road_mask.dtype, np.integer):
            raise InputError(f"road_mask must be boolean (or 0/1 integers), got {road_mask.dtype}")
        road_mask = road_mask != 0
    K = as_intrinsics(K)
    h, w = depth.shape
    if K[0, 0] < MIN_FOCAL_FRACTION * w or K[1, 1] < MIN_FOCAL_FRACTION * h:
        # Monodepth2 keeps K normalised by the image size (fx about 0.58): a field of view over
        # 174 deg in pixels, where every plane looks steep and the calibration only ever fails.
        raise InputError(
            f"K's focal lengths (fx={K[0, 0]:g}, fy={K[1, 1]:g}) cannot be pixels of the {w}x{h} depth "
            "map: a normalised K (Monodepth2's) needs its first row times the width and its second "
            "times the height"
        )
    return depth, road_mask, K
