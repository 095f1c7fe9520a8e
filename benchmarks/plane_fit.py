"""Plane-fit benchmark: roadscale's LMedS against open3d and scikit-learn on the same points.

Data (REFERENCE.md): 5,000 points, 30% outliers (obstacles 0.1-2.5 m above the
road), sigma 0.02 m, normal 2 deg off vertical, d = 1.65 m. Single-threaded.
Prints the median time per fit, the median normal and offset errors, and the
ratio of each peer's time to roadscale's. Peers are optional (dev extras).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/plane_fit.py
"""

from __future__ import annotations

import os
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

from roadscale import fit_plane  # noqa: E402
from roadscale.plane import fit_plane_lstsq  # noqa: E402
from roadscale.synth.plane_points import noisy_plane_points  # noqa: E402

TRIALS = 30
REPEATS = 20
TILT = (1.2, 1.6)  # pitch, roll: sqrt(1.2^2 + 1.6^2) = 2.0 degrees off vertical


def _roadscale(method):
    def fit(points, seed):
        f = fit_plane(points, method=method, rng=seed)
        return f.normal, f.offset

    return fit


def _lstsq_true_inliers(points, seed, inliers):
    f = fit_plane_lstsq(points[inliers])
    return f.normal, f.offset


def _open3d():
    try:
        import open3d as o3d
    except ImportError:
        return None

    def fit(points, seed):
        o3d.utility.random.seed(seed)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        (a, b, c, d), _ = cloud.segment_plane(0.05, 3, 1000)
        n = np.array([a, b, c])
        return n, -d

    return fit


def _sklearn():
    try:
        from sklearn.linear_model import RANSACRegressor
    except ImportError:
        return None

    def fit(points, seed):
        # Y (down) as a function of X and Z: a road plane is never vertical.
        model = RANSACRegressor(residual_threshold=0.05, random_state=seed)
        model.fit(points[:, [0, 2]], points[:, 1])
        a, c = model.estimator_.coef_
        n = np.array([-a, 1.0, -c])
        return n, model.estimator_.intercept_

    return fit


def angle_deg(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), -1.0, 1.0))))


def _offset_of(normal, offset):
    norm = np.linalg.norm(normal)
    normal, offset = normal / norm, offset / norm
    if normal[1] < 0:
        normal, offset = -normal, -offset
    return normal, offset


def run() -> list[dict]:
    methods = {
        "roadscale lmeds": _roadscale("lmeds"),
        "roadscale ransac (msac)": _roadscale("ransac"),
        "open3d segment_plane (1000 it)": _open3d(),
        "sklearn RANSACRegressor": _sklearn(),
        "lstsq on true inliers (floor)": "floor",
    }
    for name in [n for n, fn in methods.items() if fn is None]:
        print(f"  ({name}: not installed, skipped; pip install -e '.[bench]')")
        del methods[name]
    datasets = [noisy_plane_points(5000, 0.3, 0.02, 1.65, *TILT, rng=s) for s in range(TRIALS)]
    times = {name: [] for name in methods}
    n_err = {name: [] for name in methods}
    d_err = {name: [] for name in methods}
    # Round robin over the methods for every point set, so that clock drift and cache warmth
    # fall on all of them alike.
    for seed, (points, normal, inliers) in enumerate(datasets):
        for name, fn in methods.items():
            if fn == "floor":
                call = lambda p=points, i=inliers: _lstsq_true_inliers(p, 0, i)  # noqa: E731
            else:
                call = lambda p=points, s=seed, f=fn: f(p, s)  # noqa: E731
            est_n, est_d = _offset_of(*call())
            n_err[name].append(angle_deg(est_n, normal))
            d_err[name].append(abs(est_d / 1.65 - 1))
            for _ in range(REPEATS):
                start = time.perf_counter()
                call()
                times[name].append(time.perf_counter() - start)
    rows = [
        {
            "method": name,
            "ms": 1e3 * float(np.median(times[name])),
            "normal_err_deg": float(np.median(n_err[name])),
            "offset_err_pct": 100 * float(np.median(d_err[name])),
        }
        for name in methods
    ]
    base = rows[0]["ms"]
    for row in rows:
        row["time_vs_roadscale"] = row["ms"] / base
    return rows


def main() -> None:
    rows = run()
    print(f"plane fit, 5000 points, 30% outliers, sigma 0.02 m, {TRIALS} point sets, 1 thread")
    print("| method | median ms | normal error (deg, median) | offset error (%) | time / roadscale |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['method']} | {r['ms']:.3f} | {r['normal_err_deg']:.4f} | "
            f"{r['offset_err_pct']:.3f} | {r['time_vs_roadscale']:.1f}x |"
        )
    lmeds = rows[0]
    floor = rows[-1]
    print(
        f"\nLMedS: {lmeds['ms']:.3f} ms (target <= 1 ms); normal error "
        f"{lmeds['normal_err_deg'] / floor['normal_err_deg']:.2f}x the true-inlier lstsq floor "
        "(target <= 1.2x)"
    )


if __name__ == "__main__":
    main()
