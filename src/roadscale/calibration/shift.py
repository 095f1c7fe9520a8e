"""The road's scale and disparity shift: what a self-supervised network's inverse depth is off by.

A self-supervised network's inverse depth is affine in the true one, not only proportional:
``1 / z = relative_inverse_depth / scale + shift`` (``shift`` in 1/m). The scale-only
calibration cannot see ``shift``: a shift in inverse depth maps space by a projective
transformation about the camera centre, which keeps the road a plane, only tilted (by about
``atan(h * shift)``). What pins the shift is the road's true inverse depth, known in every road
pixel once the road's normal is known: a road point of ray ``q = K^-1 (u, v, 1)`` under a road
``n . X = h`` has ``1 / z = n . q / h``, which is zero at the horizon and linear in the pixel.
So with the camera's mounting (pitch and roll to the road, level by default) the shift is the
network's inverse depth at the true horizon, and a line fit of the road pixels' relative inverse
depth against their true inverse depth gives the scale and the shift together.

The horizon is the whole of it: a mounting pitch off by ``e`` radians moves the fitted shift by
``e / h`` (1 deg at 1.65 m: 0.0106 1/m, a third of the inverse depth at 30 m). On KITTI's frames
here the LiDAR's road is level within 0.45 deg (drive 0060), and a pitch assumed 0.5 deg off
costs 1-8% Abs Rel, 1 deg off more than the shift gains (docs/evaluation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..nominal import NOMINAL_CAMERA_HEIGHT

__all__ = ["ShiftFit", "fit_scale_and_shift", "HORIZON_NOTE"]

#: What a run says once a camera whose pitch is not given gets a scale + shift calibration.
HORIZON_NOTE = (
    "scale+shift takes the horizon from the camera's mounting, here taken as level; a pitch 1 deg "
    f"off moves the shift by {math.radians(1.0) / NOMINAL_CAMERA_HEIGHT:.4f} 1/m at "
    f"{NOMINAL_CAMERA_HEIGHT:g} m (on KITTI frames: Abs Rel 0.176 -> 0.205-0.213, where scale-only "
    "gives 0.186): give pitch_deg in the camera file or --pitch, or --calibration scale"
)

#: Tukey's biweight cutoff in robust sigmas: the plane fit's own inlier rule (2.5 sigma), not the
#: usual 4.685, because the fit sees every window pixel of the mask, cars and kerbs included (on the
#: 49 shared frames: Abs Rel 0.1765 against 0.1782 at 4.685 with ESPNetv2, 0.1740 against 0.1775
#: with the ground detector).
_BIWEIGHT_C = 2.5
#: 1 / Phi^-1(3/4): a median absolute deviation to a Gaussian sigma.
_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class ShiftFit:
    """A road line fit ``relative_inverse = scale * (true_inverse - shift)``.

    Attributes:
        scale: metres per unit of the network's depth (as the scale-only calibration's).
        shift: metric inverse-depth shift (1/m): ``1 / z = relative_inverse / scale + shift``.
        shift_std: the shift's standard error from the road pixels alone (1/m; the mounting's
            error adds ``pitch error / h`` on top of it).
        relative_residual: the robust sigma of the road's relative residuals (0.02: 2%).
        num_points: the road points with weight in the fit.
        horizon_tilt_deg: ``atan(h * shift)`` in degrees, the tilt of the scale-only plane the
            shift explains.
    """

    scale: float
    shift: float
    shift_std: float
    relative_residual: float
    num_points: int
    horizon_tilt_deg: float


def fit_scale_and_shift(
    points: np.ndarray,
    normal: np.ndarray,
    camera_height: float,
    initial_scale: float,
    iterations: int = 30,
) -> ShiftFit | None:
    """Fit scale and shift to road points in the network's relative unit.

    The fit is Tukey-biweight iteratively reweighted least squares on relative residuals (the
    network's error is a share of its inverse depth), started at the scale-only calibration
    (``initial_scale``, shift 0). Every step is a continuous function of the points: no random
    draws and no subset, so another backend's 1e-6 wobble in the depth, which flips a pixel of
    a road mask, moves the result by about as little (drive 0060 with the ground detector: at
    most 0.007% in scale over 5 wobbles of 40 frames, where the scale-only plane moves 1.8%).

    Args:
        points: (N, 3) every road point of the window, camera frame, relative unit.
        normal: (3,) the road's down-pointing unit normal from the camera's mounting (the horizon).
        camera_height: h in metres.
        initial_scale: the scale-only calibration's scale (metres per relative unit).
        iterations: reweighting steps at most.

    Returns:
        The fit, or None when the road pixels cannot separate shift from scale (fewer than 10
        points in front of the horizon, or no spread in their distance).
    """
    points = np.asarray(points, dtype=np.float64)
    rays = points / points[:, 2:3]
    relative_inverse = 1.0 / points[:, 2]
    true_inverse = (rays @ np.asarray(normal, dtype=np.float64)) / camera_height
    ahead = true_inverse > 0  # below the assumed horizon
    if ahead.sum() < 10:
        return None
    x, y = true_inverse[ahead], relative_inverse[ahead]
    # relative_inverse = a * true_inverse + b, with a = scale, b = -scale * shift.
    design = np.stack([x, np.ones_like(x)], axis=1) / y[:, None]  # rows / y: relative residuals
    fitted = _biweight_line(design, initial_scale, iterations)
    if fitted is None:
        return None
    a, b, weights, sigma = fitted
    used = weights > 0
    residual = 1.0 - design @ np.array([a, b])
    dof = max(int(used.sum()) - 2, 1)
    variance = float((weights * residual**2).sum()) / dof
    try:
        covariance = variance * np.linalg.inv(design.T @ (design * weights[:, None]))
    except np.linalg.LinAlgError:
        return None
    shift = -b / a
    # d shift = -(1/a) d b + (b / a^2) d a
    gradient = np.array([b / a**2, -1.0 / a])
    shift_std = float(np.sqrt(max(gradient @ covariance @ gradient, 0.0)))
    return ShiftFit(
        scale=a,
        shift=shift,
        shift_std=shift_std,
        relative_residual=sigma,
        num_points=int(used.sum()),
        horizon_tilt_deg=math.degrees(math.atan(camera_height * shift)),
    )


def _biweight_line(design: np.ndarray, initial_scale: float, iterations: int):
    """(a, b, weights, sigma) of the Tukey-biweight fit ``design @ (a, b) ~ 1`` started at
    (``initial_scale``, 0), or None where too few points keep a weight or the system is singular."""
    a, b = initial_scale, 0.0
    # The two columns apart and contiguous (the (N, 2) array's column sums took 0.27 ms a step, most
    # of a 30-step fit of 14k road pixels). Sums, not BLAS dot products: those round by the thread
    # count, and a Ray worker's or a resumed run's scale must equal a single process's to the bit.
    x, one = np.ascontiguousarray(design[:, 0]), np.ascontiguousarray(design[:, 1])
    weights = np.ones(len(design))
    sigma = math.nan
    for _ in range(iterations):
        residual = 1.0 - (a * x + b * one)
        sigma = _MAD_TO_SIGMA * _median(np.abs(residual))
        if not sigma > 0:
            break
        u = residual / (_BIWEIGHT_C * sigma)
        weights = 1.0 - u * u  # (1 - u^2)^2 inside |u| < 1, 0 outside
        np.maximum(weights, 0.0, out=weights)
        weights *= weights
        if weights.sum() < 10:
            return None
        wx, wone = weights * x, weights * one
        cross = float((wx * one).sum())
        normal_matrix = np.array([[float((wx * x).sum()), cross], [cross, float((wone * one).sum())]])
        if np.linalg.cond(normal_matrix) > 1e12:
            return None
        a_new, b_new = np.linalg.solve(normal_matrix, np.array([wx.sum(), wone.sum()]))
        converged = abs(a_new - a) <= 1e-10 * abs(a) and abs(b_new - b) <= 1e-10 * max(abs(a), 1e-300)
        a, b = float(a_new), float(b_new)
        if converged:
            break
    if not (a > 0 and math.isfinite(b)):
        return None
    return a, b, weights, sigma


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array (the same value), by one partition: a third of its time."""
    k = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, k)[k])
    low, high = np.partition(values, (k - 1, k))[k - 1 : k + 1]
    return float(0.5 * (low + high))
