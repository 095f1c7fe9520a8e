"""The camera's translation over its height, from the road's image motion alone (no depth network).

Road pixels lie on one plane ``n . X = d`` (``n`` the down-pointing normal, ``d`` the camera's
height above it). Between frames t and t+1 (``X' = R X + t``) they move by the plane-induced
homography ``H = K (R + t n^T / d) K^-1``, so the homography of the road's image motion gives
``t / d``: the translation in units of the camera height, with no depth and no unit to guess.
With the metres driven ``D`` (speed x time), ``h = D / |t / d|``. This is the classic ground-plane
calibration from ego-motion; it needs road texture (asphalt grain, markings) and a road mask.

The homography is found in two steps: sparse Lucas-Kanade tracks on the road (seeded by the motion
a level road at the nominal height would give, checked forwards and backwards) and a RANSAC fit;
then OpenCV's ECC alignment refines it on every road pixel's intensity, which is what makes a
single pair precise to about 1% (tracks alone scatter 5-10% a pair on faint texture).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import as_intrinsics
from ..geometry.road_prior import road_axes
from ..imaging import rgb_to_gray

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["PlaneMotion", "road_plane_motion", "plane_homography"]


@dataclass(frozen=True)
class PlaneMotion:
    """Frame t -> t+1 of the road plane.

    Attributes:
        translation_over_height: (3,) t / d in frame t+1's camera axes, or None on failure.
        ratio: |t| / d (NaN on failure): metres driven per metre of camera height.
        normal: (3,) the road's down-pointing unit normal in frame t's camera, or None.
        rotation_deg: the camera's rotation between the frames (degrees).
        tracks, inliers: road tracks that passed the forward-backward check, and the RANSAC inliers.
        ok, reason: failure reason, one of ``too_few_tracks``, ``too_few_inliers``, ``no_road_plane``.
        homography: (3, 3) the road's homography in pixels (frame t -> t+1), or None.
    """

    translation_over_height: np.ndarray | None
    ratio: float
    normal: np.ndarray | None
    rotation_deg: float
    tracks: int
    inliers: int
    ok: bool
    reason: str = ""
    homography: np.ndarray | None = None


def plane_homography(K: np.ndarray, R: np.ndarray, t_over_d: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(3, 3) ``K (R + (t/d) n^T) K^-1``: the image motion of the plane ``n . X = d``."""
    K = as_intrinsics(K)
    return K @ (np.asarray(R, float) + np.outer(t_over_d, normal)) @ np.linalg.inv(K)


def road_plane_motion(
    image_t: np.ndarray,
    image_next: np.ndarray,
    road_mask: np.ndarray,
    K: np.ndarray,
    guess_ratio: float,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    min_inliers: int = 30,
    max_normal_deg: float = 15.0,
    refine: bool = True,
) -> PlaneMotion:
    """t / d of the camera between two frames from the road's homography.

    Args:
        image_t, image_next: (H, W, 3) uint8 RGB of the two frames (one pinhole camera).
        road_mask: (H, W) bool road pixels of frame t (the near road: a mask that runs to the
            horizon adds pixels that hardly move).
        K: (3, 3) intrinsics of the images.
        guess_ratio: the expected |t| / d (metres driven over the nominal height): seeds the tracks.
        pitch_deg, roll_deg: the camera's expected mounting (the road normal to pick among the
            homography's decompositions).
        min_inliers: fewer RANSAC inliers is a failure.
        max_normal_deg: a plane normal further than this from the expected one is a failure.
        refine: refine the tracks' homography by ECC on the road's intensities.
    """
    import cv2

    K = as_intrinsics(K)
    if image_t.shape != image_next.shape or image_t.shape[:2] != road_mask.shape:
        raise InputError(
            f"frames {image_t.shape}, {image_next.shape} and road mask {road_mask.shape} must share a grid"
        )
    failed = lambda reason, tracks=0, inliers=0: PlaneMotion(  # noqa: E731
        None, float("nan"), None, float("nan"), tracks, inliers, False, reason
    )
    _, expected, forward = road_axes(pitch_deg, roll_deg)
    mask8 = np.ascontiguousarray(road_mask, dtype=np.uint8)
    if int(mask8.sum()) < 50 * min_inliers:
        return failed("too_few_tracks")
    gray_t, gray_next = rgb_to_gray(image_t), rgb_to_gray(image_next)
    points = cv2.goodFeaturesToTrack(gray_t, 3000, 0.0005, 4, mask=mask8 * 255, blockSize=5)
    if points is None or len(points) < min_inliers:
        return failed("too_few_tracks", 0 if points is None else len(points))
    # Seed each track where a level road at the nominal height would move it (the near road moves
    # tens of pixels a frame, more than the pyramid finds from zero on faint texture), fit, then
    # track again from that fit: a nominal height 30% off still seeds the near road far off.
    H = plane_homography(K, np.eye(3), -guess_ratio * forward, expected)
    for _ in range(2):
        p, q = _track(gray_t, gray_next, points, H)
        if len(p) < min_inliers:
            return failed("too_few_tracks", len(p))
        H, inliers = cv2.findHomography(p, q, cv2.RANSAC, 1.0, maxIters=5000, confidence=0.999)
        count = 0 if inliers is None else int(inliers.sum())
        if H is None or count < min_inliers:
            return failed("too_few_inliers", len(p), count)
    if refine:
        H = _refine_ecc(gray_t, gray_next, mask8, H)
    n, rotations, translations, normals = cv2.decomposeHomographyMat(H, K)
    best = max(range(n), key=lambda i: float(normals[i].ravel() @ expected))
    normal = normals[best].ravel()
    if np.degrees(np.arccos(np.clip(normal @ expected, -1.0, 1.0))) > max_normal_deg:
        return failed("no_road_plane", len(p), count)
    t = translations[best].ravel()
    rotation = np.degrees(np.linalg.norm(cv2.Rodrigues(rotations[best])[0]))
    return PlaneMotion(t, float(np.linalg.norm(t)), normal, float(rotation), len(p), count, True, "", H)


def _track(gray_t: np.ndarray, gray_next: np.ndarray, points: np.ndarray, H_seed: np.ndarray):
    """(N, 2) points of frame t and where Lucas-Kanade finds them in frame t+1, from ``H_seed``'s
    guess, kept when tracking back lands within 0.5 px of the start."""
    import cv2

    seed = cv2.perspectiveTransform(points, H_seed)
    lk = {"winSize": (21, 21), "maxLevel": 3, "flags": cv2.OPTFLOW_USE_INITIAL_FLOW}
    moved, status, _ = cv2.calcOpticalFlowPyrLK(gray_t, gray_next, points, seed.copy(), **lk)
    back, status_back, _ = cv2.calcOpticalFlowPyrLK(gray_next, gray_t, moved, points.copy(), **lk)
    returned = np.linalg.norm(back - points, axis=2)[:, 0] < 0.5
    good = (status[:, 0] == 1) & (status_back[:, 0] == 1) & returned
    return points[good, 0], moved[good, 0]


def _refine_ecc(gray_t: np.ndarray, gray_next: np.ndarray, mask8: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``H`` refined by ECC over frame t's road pixels, or ``H`` itself if ECC does not converge.

    Both frames are cut to the mask's bounding box (ECC's cost is per pixel of it), in whose
    coordinates the homography is ``B^-1 H B`` (``B`` the box's offset); ECC leaves out the
    pixels that move out of the box.
    """
    import cv2

    rows, cols = np.nonzero(mask8.any(axis=1))[0], np.nonzero(mask8.any(axis=0))[0]
    if len(rows) == 0:
        return H
    top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    box = np.array([[1.0, 0.0, left], [0.0, 1.0, top], [0.0, 0.0, 1.0]])
    unbox = np.linalg.inv(box)
    warp = unbox @ H @ box
    cut = lambda image: np.ascontiguousarray(image[top:bottom, left:right])  # noqa: E731
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 1e-5)
    try:
        _, warp = cv2.findTransformECC(
            cut(gray_t),
            cut(gray_next),
            (warp / warp[2, 2]).astype(np.float32),
            cv2.MOTION_HOMOGRAPHY,
            criteria,
            cut(mask8),
            5,
        )
    except cv2.error:
        return H  # a blurred or washed-out pair: the tracks' fit stands
    return box @ warp.astype(np.float64) @ unbox
