"""Ground truth per frame: roadscale against Monodepth2's own ``generate_depth_map``, side by side.

Both read the calibration and the scan from disk and return the (375, 1242) map, on every
real drive-0060 scan in ../shared; the maps must be identical (bit for bit). Monodepth2's
``kitti_utils.py`` is not part of roadscale: pass a checkout of nianticlabs/monodepth2 with
``--monodepth2`` (without it the plain-loop reference of tests/test_kitti.py is the peer).

    python benchmarks/ground_truth.py --monodepth2 PATH/TO/monodepth2 [--kitti-date DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from roadscale.kitti import generate_depth_map


def _monodepth2(path: Path):
    if not hasattr(np, "int"):
        setattr(np, "int", int)  # noqa: B010 (Monodepth2, 2019, writes np.int: removed from NumPy 1.24)
    spec = importlib.util.spec_from_file_location("monodepth2_kitti_utils", path / "kitti_utils.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_depth_map


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--monodepth2", type=Path, default=None)
    parser.add_argument("--kitti-date", type=Path, default=Path("../shared/data/kitti_raw/2011_09_26"))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scans = sorted(
        (args.kitti_date / "2011_09_26_drive_0060_sync" / "velodyne_points" / "data").glob("*.bin")
    )
    if not scans:
        sys.exit(f"no Velodyne scans under {args.kitti_date}")
    if args.monodepth2 is not None:
        peer, peer_name = _monodepth2(args.monodepth2), "Monodepth2 kitti_utils.generate_depth_map"
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from test_kitti import reference_depth_map

        from roadscale.kitti import load_raw_calibration, load_velodyne_points

        def peer(calib_dir, velo, cam=2, vel_depth=True):
            return reference_depth_map(load_raw_calibration(calib_dir, cam), load_velodyne_points(velo))

        peer_name = "plain loop of the same rule (tests/test_kitti.py)"
    ours_t, peer_t = [], []
    for _ in range(args.repeats):
        for scan in scans:  # round robin: the two see the same cache state
            t = time.perf_counter()
            a = generate_depth_map(args.kitti_date, scan, 2, True)
            ours_t.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = peer(str(args.kitti_date), str(scan), 2, True)
            peer_t.append(time.perf_counter() - t)
            assert a.shape == b.shape and np.array_equal(a, b), f"maps differ on {scan.name}"
    o, p = 1e3 * np.median(ours_t), 1e3 * np.median(peer_t)
    print(
        f"ground truth per frame, {len(scans)} real scans x {args.repeats}, calibration and scan read "
        "from disk each time; every map identical:"
    )
    print("| implementation | median ms | speed vs the peer |")
    print("| --- | --- | --- |")
    print(f"| roadscale.kitti.generate_depth_map | {o:.2f} | {p / o:.2f}x |")
    print(f"| {peer_name} | {p:.2f} | 1.00x |")


if __name__ == "__main__":
    main()
