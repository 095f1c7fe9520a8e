"""Framings on real frames: KITTI's own network on KITTI frames cut to narrower lenses.

The real frames in ../shared (drive 0060's 40 and drive 0023's 7, Velodyne or projected LiDAR)
are cut about the principal point to narrower images with KITTI's focal length: 667 columns
(a 49 deg lens on a 16:9 sensor, the field of view of a 1936x1216 camera at f 2170), 500 (4:3,
38 deg, a 2464x2056 camera at f 3894 sees 35 deg), 900 (2.4:1) and the whole 1242. Each cut is
a camera the network (RT-MonoDepth-S, trained on KITTI at 640x192) has not seen, whose ground
truth is KITTI's. Every framing predicts every frame; the road is Intel's road-segmentation-adas
(no LiDAR); Abs Rel on the LiDAR pixels inside both the Garg crop and the crop framing's window
(the pixels every framing predicts).

Per cut and framing: the GT-median row's Abs Rel, ours (the road scale), and our scale / the
GT-median scale per frame (median and IQR).

    python benchmarks/real_framing.py [--shared ../shared] [--framings focal,crop,squash,pad]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from cameras import crop_window, floor_for, score_frame, summarise

from roadscale.camera import Camera
from roadscale.kitti import KittiFrames
from roadscale.kitti.split import SplitEntry
from roadscale.networks.checkpoint import load_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.road_sources import road_source_from_spec

CUTS = {"whole 1242x375": None, "900x375 (2.4:1)": 900, "667x375 (16:9)": 667, "500x375 (4:3)": 500}
# Garg's crop (rows, columns as fractions of the image), the evaluation protocol's.
GARG = (0.40810811, 0.99189189, 0.03594771, 0.96405229)


def frames_of(shared: Path) -> KittiFrames:
    drives = (("2011_09_26/2011_09_26_drive_0060_sync", 40), ("2011_09_26/2011_09_26_drive_0023_sync", 7))
    entries = [SplitEntry(folder, i) for folder, n in drives for i in range(n)]
    return KittiFrames(entries, raw_root=shared / "data" / "kitti_raw")


def cut(frames: KittiFrames, i: int, width: int | None) -> tuple[np.ndarray, Camera, np.ndarray]:
    """The frame cut to ``width`` columns about its principal point: image, camera, masked GT."""
    image, K = frames.image(i), frames.calibration(i).K
    H, W = image.shape[:2]
    gt = frames.ground_truth(i)[0]
    garg = np.zeros(gt.shape, dtype=bool)
    garg[int(GARG[0] * H) : int(GARG[1] * H), int(GARG[2] * W) : int(GARG[3] * W)] = True
    gt = np.where(garg, gt, 0.0)
    camera = Camera.from_K(K, (H, W), camera_height=1.65)
    if width is None:
        return image, camera, gt
    left = int(round(K[0, 2] - width / 2))
    sl = slice(left, left + width)
    return np.ascontiguousarray(image[:, sl]), camera.cropped(0, left, H, width), gt[:, sl]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--framings", default="focal,crop,squash,pad")
    parser.add_argument("--calibrations", default="scale,scale+shift", help="comma-separated kinds")
    parser.add_argument("--road-source", default=None, help="default: road-segmentation-adas")
    args = parser.parse_args()
    frames = frames_of(args.shared)
    checkpoint = args.shared / "models" / "rtmonodepth-s" / "mono_640x192"
    model = load_depth_model(checkpoint)
    adas = args.shared / "models" / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    road = road_source_from_spec(args.road_source or f"adas:{adas}")
    grid = (model.height, model.width)
    road_name = args.road_source or "road-segmentation-adas"
    print(f"{len(frames)} real KITTI frames; RT-MonoDepth-S 640x192; road: {road_name}\n")
    print(
        "| cut | framing | calibration | GT-median Abs Rel | ours Abs Rel | ours / GT-median | "
        "median(ours) / median(LiDAR): median (IQR) | interval coverage (width) | frames with a scale |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, width in CUTS.items():
        for framing in args.framings.split(","):
            for calibration in args.calibrations.split(","):
                pipeline, rows = None, []
                for i in range(len(frames)):
                    image, camera, gt = cut(frames, i, width)
                    if pipeline is None or pipeline.camera != camera:
                        pipeline = MetricDepthPipeline(
                            model,
                            road,
                            camera,
                            framing,
                            calibration=calibration,
                            interval_floor=floor_for(checkpoint, calibration),
                        )
                        window = crop_window(grid, camera)
                    rows.append(score_frame(pipeline, image, gt, window))
                print(f"| {name} | {framing} | {calibration} | {summarise(rows)} |", flush=True)


if __name__ == "__main__":
    main()
