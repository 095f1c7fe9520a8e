"""Robust plane fitting: vectorised Least Median of Squares (the paper's choice) and MSAC.

Both draw many minimal samples (3 points) at once and score every hypothesis
with the residuals laid out (hypotheses, points) in float32, keep the best one,
then refit by total least squares on its inliers: the robust search makes the
fit safe, the refit makes it accurate.

LMedS scores in two stages to stay under a millisecond: every hypothesis on a
small random subset, then the best few on a larger one by their median. The
first stage ranks by a lower quantile (40%) than the median, so that a small
subset that happens to hold fewer than half inliers still ranks the true plane
first when the whole cloud has close to 50% outliers. The refit afterwards
uses every point, so the subsets only decide which hypothesis seeds it.
"""

from __future__ import annotations

import numpy as np

from .result import DegenerateFitError, PlaneFit

__all__ = ["fit_plane", "fit_plane_lstsq"]

# Rousseeuw & Leroy: consistency factor of the median absolute residual for a Gaussian.
_MAD_TO_SIGMA = 1.4826
# Points within this many robust sigmas of the plane are inliers.
_INLIER_SIGMAS = 2.5
# Two-stage LMedS scoring: all hypotheses on a small subset, the best few on a larger one.
_COARSE_SUBSET = 128
_COARSE_QUANTILE = 0.4
_FINE_CANDIDATES = 16


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be an (N, 3) array, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points contain non-finite values; drop them before fitting")
    if points.shape[0] < 3:
        raise DegenerateFitError(f"a plane needs at least 3 points, got {points.shape[0]}")
    return points


def _orient_down(normal: np.ndarray, offset: float) -> tuple[np.ndarray, float]:
    if normal[1] < 0 or (normal[1] == 0 and offset < 0):
        return -normal, -offset
    return normal, offset


def _plane_from_moments(moments: np.ndarray) -> tuple[np.ndarray, float]:
    """Total least squares plane from the 4x4 moment matrix sum([p, 1] [p, 1]^T) of its points."""
    count = moments[3, 3]
    if count < 3:
        raise DegenerateFitError(f"a plane needs at least 3 points, got {int(count)}")
    centroid = moments[:3, 3] / count
    cov = moments[:3, :3] - count * np.outer(centroid, centroid)
    eigval, eigvec = np.linalg.eigh(cov)
    # eigval ascending; a second eigenvalue near zero means the points are on a line.
    if eigval[2] <= 0 or eigval[1] <= 1e-12 * eigval[2]:
        raise DegenerateFitError("the points are collinear or coincident")
    normal = eigvec[:, 0]
    return _orient_down(normal, float(normal @ centroid))


def _homogeneous_t(points: np.ndarray) -> np.ndarray:
    """(4, N) contiguous rows x, y, z, 1: residuals and moments are then plain matrix products."""
    out = np.empty((4, len(points)))
    out[:3] = points.T
    out[3] = 1.0
    return out


def fit_plane_lstsq(points: np.ndarray) -> PlaneFit:
    """Total least squares plane through all (N, 3) ``points`` (no outlier rejection)."""
    points = _as_points(points)
    pht = _homogeneous_t(points)
    normal, offset = _plane_from_moments(pht @ pht.T)
    residuals = points @ normal - offset
    return PlaneFit(
        normal=normal,
        offset=offset,
        inliers=np.ones(len(points), dtype=bool),
        residual_scale=float(np.sqrt(np.mean(residuals**2))),
        method="lstsq",
    )


def _hypotheses(points: np.ndarray, count: int, rng: np.random.Generator):
    """Planes through ``count`` random point triplets: (M, 3) unit normals and (M,) offsets."""
    idx = rng.integers(0, len(points), size=(3, count))
    p0 = points[idx[0]]
    a = (points[idx[1]] - p0).T
    b = (points[idx[2]] - p0).T
    # The cross product written out: np.cross is several times slower on small arrays.
    normals = np.empty((count, 3))
    normals[:, 0] = a[1] * b[2] - a[2] * b[1]
    normals[:, 1] = a[2] * b[0] - a[0] * b[2]
    normals[:, 2] = a[0] * b[1] - a[1] * b[0]
    norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    # |a x b| = |a||b| sin(angle): reject nearly collinear or repeated triplets, whatever the unit.
    lengths = np.sqrt(np.einsum("ij,ij->j", a, a) * np.einsum("ij,ij->j", b, b))
    good = norms > 1e-6 * lengths
    normals = normals[good] / norms[good, None]
    offsets = np.einsum("ij,ij->i", normals, p0[good])
    return normals, offsets


def _residual_table(normals: np.ndarray, offsets: np.ndarray, subset: np.ndarray) -> np.ndarray:
    """|n . p - d| for every hypothesis (rows) and subset point (columns), float32 contiguous."""
    table = normals.astype(np.float32) @ subset.T.astype(np.float32)
    table -= offsets.astype(np.float32)[:, None]
    np.abs(table, out=table)
    return table


def _row_quantiles(table: np.ndarray, q: float = 0.5) -> np.ndarray:
    """Per-row order statistic at q (the lower median for q = 0.5); partitions ``table`` in place."""
    k = min(int(q * table.shape[1]), table.shape[1] - 1)
    table.partition(k, axis=1)
    return table[:, k]


def _subset(points: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    if len(points) <= size:
        return points
    # With replacement: a repeated point changes a median by nothing that matters here,
    # and drawing this way is several times cheaper than a permutation.
    return points[rng.integers(0, len(points), size=size)]


def _lmeds_search(points, normals, offsets, score_subset, rng):
    coarse = _subset(points, min(_COARSE_SUBSET, score_subset), rng)
    medians = _row_quantiles(_residual_table(normals, offsets, coarse), _COARSE_QUANTILE)
    if len(normals) > _FINE_CANDIDATES and score_subset > _COARSE_SUBSET:
        keep = np.argpartition(medians, _FINE_CANDIDATES - 1)[:_FINE_CANDIDATES]
        normals, offsets = normals[keep], offsets[keep]
        fine = _subset(points, score_subset, rng)
        medians = _row_quantiles(_residual_table(normals, offsets, fine))
    best = int(np.argmin(medians))
    return normals[best], float(offsets[best])


def _msac_search(points, normals, offsets, score_subset, threshold, rng):
    subset = _subset(points, score_subset, rng)
    table = _residual_table(normals, offsets, subset)
    np.square(table, out=table)
    np.minimum(table, np.float32(threshold * threshold), out=table)
    best = int(np.argmin(table.sum(axis=1)))
    return normals[best], float(offsets[best])


def _refit(pht, normal, offset, sigma, iterations):
    """Alternate inlier selection (|r| <= 2.5 sigma) and TLS refits; returns plane, inliers, sigma."""
    plane = np.append(normal, -offset)
    inliers = np.abs(plane @ pht) <= _INLIER_SIGMAS * sigma
    for _ in range(iterations):
        weights = inliers.astype(np.float64)
        try:
            normal, offset = _plane_from_moments((pht * weights) @ pht.T)
        except DegenerateFitError:
            break
        plane = np.append(normal, -offset)
        residuals = plane @ pht
        dof = max(np.count_nonzero(inliers) - 3, 1)
        sigma = float(np.sqrt(np.dot(residuals * residuals, weights) / dof))
        if sigma == 0.0:
            break
        new_inliers = np.abs(residuals) <= _INLIER_SIGMAS * sigma
        if np.array_equal(new_inliers, inliers):
            break
        inliers = new_inliers
    return normal, offset, inliers, sigma


def fit_plane(
    points: np.ndarray,
    method: str = "lmeds",
    rng: np.random.Generator | int | None = 0,
    num_hypotheses: int = 300,
    score_subset: int = 1024,
    threshold: float | None = None,
    refit_iterations: int = 3,
) -> PlaneFit:
    """Fit a plane robustly to 3D points.

    Args:
        points: (N, 3) points, any unit, N >= 3.
        method: "lmeds" (Least Median of Squares: the hypothesis with the
            smallest median squared residual; needs no threshold), "ransac"
            (MSAC: the smallest sum of squared residuals truncated at
            ``threshold``) or "lstsq" (total least squares, no outlier rejection).
        rng: seed or numpy Generator; the same seed gives the same fit.
        num_hypotheses: number of minimal samples scored at once.
        score_subset: hypotheses are scored on at most this many random points.
        threshold: MSAC inlier threshold in the unit of the points; by default
            1% of the points' median distance from the origin, so that it
            follows the unknown scale of relative depth.
        refit_iterations: rounds of inlier selection + total least squares.

    Returns:
        PlaneFit with the normal pointing down (+Y) and the robust residual scale.

    Raises:
        ValueError: bad shapes, non-finite points or bad options.
        DegenerateFitError: fewer than 3 points, or no three points span a plane.
    """
    points = _as_points(points)
    if method == "lstsq":
        return fit_plane_lstsq(points)
    if method not in ("lmeds", "ransac"):
        raise ValueError(f"method must be 'lmeds', 'ransac' or 'lstsq', got {method!r}")
    if num_hypotheses < 1 or score_subset < 3:
        raise ValueError("num_hypotheses must be >= 1 and score_subset >= 3")
    rng = np.random.default_rng(rng)
    n = len(points)

    normals, offsets = _hypotheses(points, num_hypotheses, rng)
    if len(normals) == 0:
        raise DegenerateFitError("every sampled triplet was collinear: the points span no plane")

    pht = _homogeneous_t(points)
    if method == "lmeds":
        normal, offset = _lmeds_search(points, normals, offsets, score_subset, rng)
        residuals_sq = np.square(np.append(normal, -offset) @ pht)
        half = n // 2
        median_sq = float(np.partition(residuals_sq, half)[half])
        sigma = _MAD_TO_SIGMA * (1.0 + 5.0 / max(n - 3, 1)) * np.sqrt(median_sq)
    else:
        if threshold is None:
            threshold = 0.01 * float(np.median(np.linalg.norm(points, axis=1)))
        if not threshold > 0:
            raise ValueError(f"threshold must be > 0, got {threshold}")
        normal, offset = _msac_search(points, normals, offsets, score_subset, threshold, rng)
        sigma = threshold / _INLIER_SIGMAS

    if sigma <= 0:
        # At least half of the points lie exactly on the plane: they are the fit.
        normal, offset = _orient_down(normal, offset)
        inliers = np.abs(points @ normal - offset) <= 1e-9 * np.abs(offset)
        return PlaneFit(normal, float(offset), inliers, 0.0, method)

    normal, offset, inliers, sigma = _refit(pht, normal, offset, sigma, refit_iterations)
    normal, offset = _orient_down(normal, offset)
    return PlaneFit(
        normal=normal,
        offset=float(offset),
        inliers=inliers,
        residual_scale=float(sigma),
        method=method,
    )
