"""Road models on the real KITTI frames: LiDAR road recall, false road, CPU time, side by side.

For every frame of drive 0060 (Velodyne scans) the LiDAR ground plane is
fitted; road recall is the share of LiDAR ground pixels inside the paper's
flat-road window that a model labels road, false road the share of LiDAR
obstacle pixels (more than 0.5 m above the plane) that it labels road.
The ground detector runs on RT-MonoDepth-S's depth and is scored by precision
(the share of its pixels with a LiDAR return that are ground).

    python benchmarks/road_models.py [--shared ../shared] [--frames 40]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from roadscale.imaging import resize_nearest
from roadscale.kitti import KittiFrames, SplitEntry, lidar_ground


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    models = args.shared / "models"
    from roadscale.ground import GroundDetector
    from roadscale.networks import load_depth_model
    from roadscale.networks.segmentation import load_road_model

    entries = [SplitEntry("2011_09_26/2011_09_26_drive_0060_sync", i) for i in range(args.frames)]
    frames = KittiFrames(entries, args.shared / "data" / "kitti_raw")
    images = [frames.image(i) for i in range(len(entries))]
    grounds = [lidar_ground(frames.velodyne(i), frames.calibration(i)) for i in range(len(entries))]
    specs = [
        f"espnetv2:{models}/espnetv2/espnetv2_s_2.0_city_1024x512.pth@256x896",
        f"espnetv2:{models}/espnetv2/espnetv2_s_2.0_city_1024x512.pth@320x1024",
        f"espnet:{models}/espnet_p_2_q_8.pth@312x1024",
        f"espnet:{models}/espnet_p_2_q_8.pth@624x2048",
        f"adas:{models}/road-segmentation-adas-0001/road-segmentation-adas-0001.xml@256x896",
        f"adas:{models}/road-segmentation-adas-0001/road-segmentation-adas-0001.xml@192x640",
    ]
    print(f"{len(entries)} frames of drive 0060, {args.threads} threads")
    print(
        "| road source @ input | road recall | false road: mean / worst | frames < 100 road px | ms/frame |"
    )
    print("| --- | --- | --- | --- | --- |")
    for spec in specs:
        try:
            model = load_road_model(spec)
        except Exception as exc:  # an optional runtime may be absent: say so, measure the rest
            print(f"| {spec.split(':')[0]} @ {spec.split('@')[1]} | not run: {exc} | | | |")
            continue
        model.road_mask(images[0])  # warm-up
        recall, false_road, few, times = [], [], 0, []
        for image, ground in zip(images, grounds, strict=True):
            start = time.perf_counter()
            mask = model.road_mask(image)
            times.append(time.perf_counter() - start)
            recall.append(mask[ground.window_mask].mean())
            false_road.append(mask[ground.obstacle_mask].mean())
            few += int(mask[ground.window_mask].sum() < 100)
        name = f"{spec.split(':')[0]} @ {spec.split('@')[1]}"
        print(
            f"| {name} | {np.mean(recall):.3f} | {100 * np.mean(false_road):.1f}% / "
            f"{100 * np.max(false_road):.1f}% | {few} | {1e3 * np.median(times):.0f} |"
        )
    depth_model = load_depth_model(models / "rtmonodepth-s" / "mono_640x192")
    detector = GroundDetector()
    precision, times = [], []
    for i, ground in enumerate(grounds):
        depth = depth_model.predict_depth(images[i])[0]
        K = frames.calibration(i).K_for(depth.shape)
        start = time.perf_counter()
        mask = detector.road_mask(depth, K)
        times.append(time.perf_counter() - start)
        full = resize_nearest(mask, ground.ground_mask.shape)
        lidar = full & (ground.ground_mask | ground.obstacle_mask)
        precision.append((full & ground.ground_mask).sum() / max(lidar.sum(), 1))
    print(
        f"| ground detector on RT-MonoDepth-S depth @ 192x640 | precision {np.mean(precision):.3f} "
        f"(worst frame {np.min(precision):.3f}) | | | {1e3 * np.median(times):.0f} |"
    )


if __name__ == "__main__":
    main()
