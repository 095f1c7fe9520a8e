"""Ground-truth generation per frame: roadscale's vectorised rule against a plain loop of the same rule.

The loop is the reference implementation kept in tests/test_kitti.py (Python
loops and a Counter, as the original). Both run on the real drive-0060 scans.

    python benchmarks/ground_truth.py [../shared/data/kitti_raw/2011_09_26]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_kitti import reference_depth_map  # noqa: E402

from roadscale.kitti import depth_map_from_velodyne, load_raw_calibration, load_velodyne_points  # noqa: E402


def main() -> None:
    date = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/kitti_raw/2011_09_26")
    scans = sorted((date / "2011_09_26_drive_0060_sync" / "velodyne_points" / "data").glob("*.bin"))[:10]
    if not scans:
        sys.exit(f"no Velodyne scans under {date}")
    calib = load_raw_calibration(date, 2)
    ours, loop = [], []
    for path in scans:
        points = load_velodyne_points(path)
        t = time.perf_counter()
        a = depth_map_from_velodyne(points, calib)
        ours.append(time.perf_counter() - t)
        t = time.perf_counter()
        b = reference_depth_map(calib, points)
        loop.append(time.perf_counter() - t)
        assert np.array_equal(a, b)
    o, r = 1e3 * np.median(ours), 1e3 * np.median(loop)
    print(f"ground truth per frame (375x1242, {len(scans)} real scans, identical maps):")
    print("| implementation | median ms | ratio |")
    print("| --- | --- | --- |")
    print(f"| roadscale (vectorised) | {o:.1f} | 1.0x |")
    print(f"| plain loop of the same rule | {r:.1f} | {r / o:.1f}x |")


if __name__ == "__main__":
    main()
