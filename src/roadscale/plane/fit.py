"""Robust plane fitting: vectorised Least Median of Squares (the paper's choice) and MSAC.

Both draw many minimal samples (3 points) at once and score every hypothesis
with the residuals laid out (hypotheses, points) in float32, keep the best one,
then refine it by iteratively reweighted total least squares (Tukey's
biweight, the robust scale held fixed): the robust search makes the fit safe,
the refinement makes it accurate and independent of the random sample.

LMedS scores in two stages to stay under a millisecond: every hypothesis on a
small random subset, then the best few on a larger one by their median. The
first stage ranks by a lower quantile (40%) than the median, so that a small
subset that happens to hold fewer than half inliers still ranks the true plane
first when the whole cloud has close to 50% outliers. The refit afterwards
uses every point, so the subsets only decide which hypothesis seeds it.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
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
# Tukey biweight tuning constant (95% Gaussian efficiency), in robust sigmas.
_TUKEY_C = 4.685
# The hard refits run on at most this many random points when there are many more.
_REFIT_SUBSET = 1024
# Hard-inlier refits that shrink the LMedS scale towards the noise before the biweight.
_HARD_ROUNDS = 3


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise InputError("points contain non-finite values; drop them before fitting")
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
        inlier_mask=np.ones(len(points), dtype=bool),
        residual_scale=float(np.sqrt(np.mean(residuals**2))),
        method="lstsq",
    )


def _hypotheses(pht: np.ndarray, count: int, rng: np.random.Generator):
    """Planes through ``count`` random point triplets: (M, 3) unit normals and (M,) offsets.

    ``pht`` is the (4, N) homogeneous point array; working on its contiguous
    coordinate rows keeps every step a flat vector operation.
    """
    x, y, z = pht[0], pht[1], pht[2]
    i0, i1, i2 = rng.integers(0, pht.shape[1], size=(3, count))
    x0, y0, z0 = x[i0], y[i0], z[i0]
    ax, ay, az = x[i1] - x0, y[i1] - y0, z[i1] - z0
    bx, by, bz = x[i2] - x0, y[i2] - y0, z[i2] - z0
    normals = np.empty((count, 3))
    normals[:, 0] = ay * bz - az * by
    normals[:, 1] = az * bx - ax * bz
    normals[:, 2] = ax * by - ay * bx
    norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    # |a x b| = |a||b| sin(angle): reject nearly collinear or repeated triplets, whatever the unit.
    lengths = np.sqrt((ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz))
    good = norms > 1e-6 * lengths
    normals = normals[good] / norms[good, None]
    offsets = normals[:, 0] * x0[good] + normals[:, 1] * y0[good] + normals[:, 2] * z0[good]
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
    """The hypothesis with the smallest median residual (two-stage scoring, see the module doc).

    Returns its normal, offset, median absolute residual and the scoring subset (on which the
    median was taken: all points when there are fewer than ``score_subset``).
    """
    coarse = _subset(points, min(_COARSE_SUBSET, score_subset), rng)
    medians = _row_quantiles(_residual_table(normals, offsets, coarse), _COARSE_QUANTILE)
    subset = coarse
    if len(normals) > _FINE_CANDIDATES and score_subset > _COARSE_SUBSET:
        keep = np.argpartition(medians, _FINE_CANDIDATES - 1)[:_FINE_CANDIDATES]
        normals, offsets = normals[keep], offsets[keep]
        subset = _subset(points, score_subset, rng)
        medians = _row_quantiles(_residual_table(normals, offsets, subset))
    else:
        medians = _row_quantiles(_residual_table(normals, offsets, subset))
    best = int(np.argmin(medians))
    return normals[best], float(offsets[best]), float(medians[best]), subset


def _robust_sigma(median_sq: float, n: int) -> float:
    """Rousseeuw's LMedS scale estimate from the median squared residual of n points."""
    return _MAD_TO_SIGMA * (1.0 + 5.0 / max(n - 3, 1)) * float(np.sqrt(median_sq))


def _msac_search(points, normals, offsets, score_subset, threshold, rng):
    subset = _subset(points, score_subset, rng)
    table = _residual_table(normals, offsets, subset)
    np.square(table, out=table)
    np.minimum(table, np.float32(threshold * threshold), out=table)
    best = int(np.argmin(table.sum(axis=1)))
    return normals[best], float(offsets[best])


def _hard_refit(pht, normal, offset, sigma):
    """One total least squares refit on |r| <= 2.5 sigma, and the residual scale of those inliers."""
    inliers = np.abs(np.append(normal, -offset) @ pht) <= _INLIER_SIGMAS * sigma
    try:
        normal, offset = _plane_from_moments((pht * inliers) @ pht.T)
    except DegenerateFitError:
        return normal, offset, sigma
    residuals = (np.append(normal, -offset) @ pht)[inliers]
    return normal, offset, float(np.sqrt(np.sum(residuals * residuals) / max(len(residuals) - 3, 1)))


def _biweight(pht, normal, offset, cutoff, iterations, tolerance):
    """Tukey-biweight iteratively reweighted total least squares with a fixed cutoff."""
    for _ in range(iterations):
        u = (np.append(normal, -offset) @ pht) / cutoff
        weights = np.square(np.maximum(1.0 - u * u, 0.0))
        try:
            new_normal, new_offset = _plane_from_moments((pht * weights) @ pht.T)
        except DegenerateFitError:
            break
        moved = abs(new_offset - offset) + abs(offset) * float(np.linalg.norm(new_normal - normal))
        normal, offset = new_normal, new_offset
        if moved < tolerance:
            break
    return normal, offset


def _refine(pht, normal, offset, sigma, iterations, pht_subset=None):
    """From the robust start: a hard-inlier refit for the scale, then Tukey-biweight IRLS.

    The LMedS scale overestimates the noise when outliers are many (the median
    residual then sits near the outliers), so the scale is re-measured on the
    2.5-sigma inliers of up to three refits first, until it stops shrinking. The final weights are a smooth
    redescending biweight with that scale held fixed (an M-step) rather than a
    hard cut: on a road that is not quite one plane (camber, a kerb inside the
    mask) a hard cut keeps whichever nearby mode the best sample happened to
    seed, so the result would move with the seed by a percent or two, while
    the biweight settles on the same plane from any start in the basin.
    The hard refits and the first biweight rounds may run on ``pht_subset``
    (a random subset, for speed); the last two biweight rounds use every point.
    Returns plane, inliers (|r| <= 2.5 sigma) and their residual scale.
    """
    for _ in range(_HARD_ROUNDS):
        normal, offset, new_sigma = _hard_refit(
            pht if pht_subset is None else pht_subset, normal, offset, sigma
        )
        done = new_sigma >= 0.95 * sigma
        sigma = max(new_sigma, 1e-9 * abs(offset))
        if done:
            break
    cutoff = _TUKEY_C * sigma
    # Biweight rounds on the subset until the plane settles, then on every point: the last
    # rounds start next to the optimum, so two of them reach it.
    if pht_subset is not None:
        normal, offset = _biweight(pht_subset, normal, offset, cutoff, iterations, 1e-2 * sigma)
    normal, offset = _biweight(
        pht, normal, offset, cutoff, 2 if pht_subset is not None else iterations, 1e-2 * sigma
    )
    residuals = np.append(normal, -offset) @ pht
    inliers = np.abs(residuals) <= _INLIER_SIGMAS * sigma
    dof = max(np.count_nonzero(inliers) - 3, 1)
    scale = float(np.sqrt(np.sum(np.square(residuals[inliers])) / dof))
    return normal, offset, inliers, scale


def fit_plane(
    points: np.ndarray,
    method: str = "lmeds",
    rng: np.random.Generator | int | None = 0,
    num_hypotheses: int = 200,
    score_subset: int = 1024,
    threshold: float | None = None,
    refit_iterations: int = 10,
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
        refit_iterations: at most this many reweighted total least squares rounds.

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
        raise InputError(f"method must be 'lmeds', 'ransac' or 'lstsq', got {method!r}")
    if num_hypotheses < 1 or score_subset < 3:
        raise InputError("num_hypotheses must be >= 1 and score_subset >= 3")
    rng = np.random.default_rng(rng)
    n = len(points)

    pht = _homogeneous_t(points)
    normals, offsets = _hypotheses(pht, num_hypotheses, rng)
    if len(normals) == 0:
        raise DegenerateFitError("every sampled triplet was collinear: the points span no plane")

    if method == "lmeds":
        normal, offset, median_abs, subset = _lmeds_search(points, normals, offsets, score_subset, rng)
        sigma = _robust_sigma(median_abs * median_abs, len(subset))
    else:
        if threshold is None:
            threshold = 0.01 * float(np.median(np.linalg.norm(points, axis=1)))
        if not threshold > 0:
            raise InputError(f"threshold must be > 0, got {threshold}")
        normal, offset = _msac_search(points, normals, offsets, score_subset, threshold, rng)
        # The scale of the hypothesis' own inliers, not the threshold: the refinement's weights
        # must follow the noise, or obstacles just above the road would pull the plane up.
        residuals = np.abs(np.append(normal, -offset) @ pht)
        inside = residuals[residuals < threshold]
        sigma = _MAD_TO_SIGMA * float(np.median(inside)) if inside.size >= 3 else threshold / _INLIER_SIGMAS

    # Exact (noise-free) points: a scale of rounding error, not zero, so the refinement is defined.
    sigma = max(sigma, 1e-9 * float(np.abs(points).max()))

    if n <= 2 * _REFIT_SUBSET:
        pht_subset = None
    elif method == "lmeds" and len(subset) >= _REFIT_SUBSET:
        pht_subset = _homogeneous_t(subset[:_REFIT_SUBSET])  # the scoring subset is a random draw too
    else:
        pht_subset = _homogeneous_t(_subset(points, _REFIT_SUBSET, rng))
    normal, offset, inliers, sigma = _refine(pht, normal, offset, sigma, refit_iterations, pht_subset)
    normal, offset = _orient_down(normal, offset)
    return PlaneFit(
        normal=normal,
        offset=float(offset),
        inlier_mask=inliers,
        residual_scale=float(sigma),
        method=method,
    )
