"""The sequence-level scale's cost per frame, beside the per-frame calibration it fuses.

Side by side in one process, one thread: ``RoadCalibrator.calibrate`` on a 192x640 frame
(with its 90% interval, and without), ``ScaleTracker.update`` per frame, and
``smooth_scales`` over a 1,000-frame sequence divided by its frames.

    python benchmarks/temporal.py
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402
from timing import median_ms  # noqa: E402

from roadscale import RoadCalibrator, ScaleTracker, smooth_scales  # noqa: E402
from roadscale.synth import plane_scene  # noqa: E402


def main() -> None:
    scene = plane_scene(shape=(192, 640), pitch_deg=0.8, roll_deg=-0.4, seed=0)
    rng = np.random.default_rng(0)
    depth = scene.depth * rng.normal(1.0, 0.02, scene.depth.shape) / 25.0
    with_interval, without = RoadCalibrator(), RoadCalibrator(interval_level=0)
    n = 1000
    scales = 25.0 * np.exp(np.cumsum(rng.normal(0, 0.01, n)) + rng.normal(0, 0.05, n))
    lows, highs = scales * 0.92, scales * 1.08
    tracker = ScaleTracker()
    state = {"i": 0}

    def one_update():
        i = state["i"] % n
        state["i"] += 1
        tracker.update(scales[i], lows[i], highs[i])

    rows = [
        ("RoadCalibrator.calibrate (with the 90% interval)", median_ms(
            lambda: with_interval.calibrate(depth, scene.road_mask, scene.K), 200)),
        ("RoadCalibrator.calibrate (interval_level=0)", median_ms(
            lambda: without.calibrate(depth, scene.road_mask, scene.K), 200)),
        ("ScaleTracker.update (online, per frame)", median_ms(one_update, 5000)),
        (f"smooth_scales over {n} frames, per frame (offline)", median_ms(
            lambda: smooth_scales(scales, lows, highs), 20) / n),
    ]  # fmt: skip
    base = rows[0][1]
    print("| step | ms per frame | / calibrate |")
    print("| --- | --- | --- |")
    for name, ms in rows:
        print(f"| {name} | {ms:.4f} | {ms / base:.3f}x |")


if __name__ == "__main__":
    main()
