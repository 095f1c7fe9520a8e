"""One full RoadCalibrator.calibrate on a 192x640 depth map with a road mask.

Side by side: the same frame calibrated with a cold window cache (a new camera
every frame) and a warm one (a video from one camera), and the plane fit alone.

    python benchmarks/calibrate.py
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402
from timing import median_ms  # noqa: E402

from roadscale import RoadCalibrator, fit_plane  # noqa: E402
from roadscale.geometry import road_prior as road_module  # noqa: E402
from roadscale.synth import plane_scene  # noqa: E402

REPEATS = 300


def main() -> None:
    scene = plane_scene(shape=(192, 640), pitch_deg=0.8, roll_deg=-0.4, seed=0)
    rng = np.random.default_rng(0)
    depth = (scene.depth * rng.normal(1.0, 0.02, scene.depth.shape) / 25.0).astype(np.float32)
    calibrator = RoadCalibrator()
    points = calibrator.road_points(depth, scene.road_mask, scene.K)

    def cold():
        road_module._cached_window.cache_clear()
        road_module._cached_indices.cache_clear()
        return calibrator.calibrate(depth, scene.road_mask, scene.K)

    warm = median_ms(lambda: calibrator.calibrate(depth, scene.road_mask, scene.K), REPEATS)
    cold_ms = median_ms(cold, REPEATS)
    sub = points[: calibrator.max_fit_points]
    fit_ms = median_ms(lambda: fit_plane(sub, rng=0), REPEATS)
    cal = calibrator.calibrate(depth, scene.road_mask, scene.K)
    print(f"RoadCalibrator.calibrate, 192x640, {len(points)} road points in the window, 1 thread")
    print("| step | median ms |")
    print("| --- | --- |")
    print(f"| calibrate, same camera as the previous frame | {warm:.3f} |")
    print(f"| calibrate, new camera (window recomputed) | {cold_ms:.3f} |")
    print(f"| plane fit alone ({len(sub)} points) | {fit_ms:.3f} |")
    print(f"\nscale {cal.scale:.4f} (true 25), target <= 2 ms: {'met' if cold_ms <= 2 else 'MISSED'}")


if __name__ == "__main__":
    main()
