"""Where the road scale's offset from the GT-median scale comes from, on an `evaluate` output.

    python scripts/scale_bias.py OUT --kitti-root ../shared/data/kitti_raw [--figure docs/img/scale_bias.png]

Per frame, from OUT/per_frame.csv and the evaluated pixels in OUT/cache/ (ground truth and
prediction on Monodepth2's mask):
- the ratio of the road scale to the GT-median scale (what is to be explained);
- the network's own unit by distance band: median(gt / pred) over the pixels whose ground truth
  is in the band, over the frame's GT-median ratio (1 everywhere if the unit did not depend on
  distance);
- for frames with a Velodyne scan, the camera-to-road distance of the LiDAR's ground plane in
  the flat-road window (the camera height the road method should have used) over the nominal h.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from roadscale.kitti import KittiFrames, lidar_ground
from roadscale.kitti.split import SplitEntry

BANDS = ((0, 10), (10, 20), (20, 30), (30, 80))


def _entry(name: str) -> SplitEntry:
    # names are "<date>_<drive folder>_<frame>_<side>" (KITTI raw) as roadscale writes them
    stem, side = name.rsplit("_", 1)
    folder_part, frame = stem.rsplit("_", 1)
    date = folder_part[:10]
    return SplitEntry(f"{date}/{folder_part[11:]}", int(frame), side)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out", type=Path)
    parser.add_argument("--kitti-root", type=Path, required=True)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args()
    rows = [r for r in csv.DictReader(open(args.out / "per_frame.csv")) if r["road_ok"] == "True"]
    h = json.loads((args.out / "results.json").read_text())["config"]["camera_height"]
    road_ratio, bands, lidar_h = [], {b: [] for b in BANDS}, []
    for r in rows:
        gt_scale = float(r["gt_median_scale"])
        road_ratio.append(float(r["road_scale"]) / gt_scale)
        with np.load(args.out / "cache" / f"{r['name']}.npz") as data:
            gt, pred = data["gt"].astype(np.float64), data["pred"].astype(np.float64)
        for lo, hi in BANDS:
            sel = (gt >= lo) & (gt < hi)
            bands[(lo, hi)].append(np.median(gt[sel] / pred[sel]) / gt_scale if sel.sum() > 50 else np.nan)
        if r["sequence"].startswith("20"):
            frames = KittiFrames([_entry(r["name"])], raw_root=args.kitti_root)
            if frames.has_velodyne(0):
                plane = lidar_ground(frames.velodyne(0), frames.calibration(0)).window_plane
                lidar_h.append(plane.offset)
    road_ratio = np.array(road_ratio)
    print(
        f"{len(rows)} calibrated frames; road scale / GT-median scale: median {np.median(road_ratio):.3f} "
        f"(IQR {np.percentile(road_ratio, 25):.3f}-{np.percentile(road_ratio, 75):.3f})"
    )
    print(
        "| GT distance band (m) | frames | network unit in the band / frame's GT-median unit (median, IQR) |"
    )
    print("| --- | --- | --- |")
    for band, values in bands.items():
        v = np.array(values)
        v = v[np.isfinite(v)]
        print(
            f"| {band[0]}-{band[1]} | {len(v)} | {np.median(v):.3f} ({np.percentile(v, 25):.3f}-"
            f"{np.percentile(v, 75):.3f}) |"
        )
    if lidar_h:
        lh = np.array(lidar_h)
        print(
            f"LiDAR camera-to-road distance in the window, {len(lh)} frames: median {np.median(lh):.3f} m "
            f"({lh.min():.3f}-{lh.max():.3f}); nominal h {h} m: the scale from the nominal h is "
            f"{h / np.median(lh):.3f} of the one from the measured distance"
        )
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        centres = [np.mean(b) for b in BANDS]
        data = [np.array(v)[np.isfinite(v)] for v in bands.values()]
        ax.boxplot(data, positions=centres, widths=4, showfliers=False)
        ax.axhline(1.0, color="grey", lw=0.8)
        ax.axhline(np.median(road_ratio), color="C3", lw=1.2, ls="--", label="road scale / GT-median scale")
        ax.set_xticks(centres, [f"{a}-{b} m" for a, b in BANDS])
        ax.set_ylabel("unit in band / frame's GT-median unit")
        ax.set_title("The network's unit by distance (real KITTI frames)")
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=110)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
