"""The camera's translation between two frames in the unit of a predicted depth map (PnP).

Frame t's keypoints back-projected with frame t's relative depth are 3-D points in the depth's
unit; their matches in frame t+1 fix frame t+1's pose to them (``cv2.solvePnPRansac``), so the
translation comes out in the depth's own unit, whatever network made it. This is what a
Monodepth2 pose network's translation is trained to be (depth and pose share one unit), measured
instead of predicted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import as_intrinsics
from ..geometry.backproject import normalized_coordinates
from ..imaging import rgb_to_gray

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["PairMotion", "depth_pnp_translation"]


@dataclass(frozen=True)
class PairMotion:
    """Frame t -> t+1: translation (3,) and its length in depth units, the inliers, or a failure."""

    translation: np.ndarray | None
    distance: float
    inliers: int
    matches: int
    ok: bool
    reason: str = ""


def depth_pnp_translation(
    image_t: np.ndarray,
    image_next: np.ndarray,
    depth_t: np.ndarray,
    K: np.ndarray,
    max_depth_ratio: float = 20.0,
    min_inliers: int = 40,
    features: int = 3000,
    seed: int = 0,
) -> PairMotion:
    """Translation of the camera from frame t to t+1 in ``depth_t``'s unit.

    Args:
        image_t, image_next: (H, W, 3) uint8 RGB of the two frames (one camera, same size).
        depth_t: (H, W) relative depth of frame t on the images' grid (0/NaN: none).
        K: (3, 3) intrinsics of that grid.
        max_depth_ratio: keypoints deeper than this many times the median depth are not used
            (the sky, far noise: they fix rotation, not translation).
        min_inliers: fewer PnP inliers than this is a failure ("too_few_matches").
    """
    import cv2

    K = as_intrinsics(K)
    if image_t.shape != image_next.shape or image_t.shape[:2] != depth_t.shape:
        raise InputError(
            f"frames {image_t.shape}, {image_next.shape} and depth {depth_t.shape} must share a grid"
        )
    cv2.setRNGSeed(seed)
    orb = cv2.ORB_create(nfeatures=features)
    kp1, des1 = orb.detectAndCompute(rgb_to_gray(image_t), None)
    kp2, des2 = orb.detectAndCompute(rgb_to_gray(image_next), None)
    if des1 is None or des2 is None or len(kp1) < min_inliers or len(kp2) < min_inliers:
        return PairMotion(None, float("nan"), 0, 0, False, "too_few_features")
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(des1, des2, k=2)
    good = [m for m, *rest in pairs if rest and m.distance < 0.8 * rest[0].distance]
    if len(good) < min_inliers:
        return PairMotion(None, float("nan"), 0, len(good), False, "too_few_matches")
    p1 = np.array([kp1[m.queryIdx].pt for m in good])
    p2 = np.array([kp2[m.trainIdx].pt for m in good])
    u = np.clip(np.round(p1[:, 0]).astype(int), 0, depth_t.shape[1] - 1)
    v = np.clip(np.round(p1[:, 1]).astype(int), 0, depth_t.shape[0] - 1)
    z = np.asarray(depth_t, dtype=np.float64)[v, u]
    valid = np.isfinite(z) & (z > 0)
    if valid.sum() < min_inliers:
        return PairMotion(None, float("nan"), 0, len(good), False, "too_few_matches")
    valid &= z <= max_depth_ratio * np.median(z[valid])
    x, y = normalized_coordinates(K, p1[valid, 0], p1[valid, 1])
    points = np.stack([x * z[valid], y * z[valid], z[valid]], axis=1)
    # The reprojection threshold in pixels, as the grid's size sets it (a few pixels at 640 wide).
    threshold = max(1.0, depth_t.shape[1] / 320.0)
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        points,
        p2[valid],
        K,
        None,
        iterationsCount=500,
        reprojectionError=threshold,
        confidence=0.999,
        flags=cv2.SOLVEPNP_EPNP,
    )
    count = 0 if inliers is None else len(inliers)
    if not ok or count < min_inliers:
        return PairMotion(None, float("nan"), count, len(good), False, "too_few_inliers")
    index = inliers[:, 0]
    ok, rvec, tvec = cv2.solvePnP(
        points[index],
        p2[valid][index],
        K,
        None,
        rvec,
        tvec,
        useExtrinsicGuess=True,
        flags=cv2.SOLVEPNP_ITERATIVE,
    )
    t = np.asarray(tvec, dtype=np.float64).ravel()
    return PairMotion(t, float(np.linalg.norm(t)), count, len(good), bool(ok), "" if ok else "pnp_failed")
