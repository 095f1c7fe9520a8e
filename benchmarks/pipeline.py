"""CPU milliseconds per frame of each stage: depth network, road models, calibration.

Depth networks at 640x192 (Monodepth2 ResNet-18 and ResNet-50 with random
weights, RT-MonoDepth-S), the road models at their default inputs, the ground
detector and RoadCalibrator.calibrate on the network's 192x640 output; then the
calibration's share of a frame's total for each road source.

    python benchmarks/pipeline.py [--shared ../shared] [--threads 2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from timing import median_ms

from roadscale import RoadCalibrator
from roadscale.imaging import resize_mask
from roadscale.networks import DepthModel, build_depth_networks, load_depth_model


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    models = args.shared / "models"
    from roadscale.ground import GroundDetector
    from roadscale.kitti import KittiFrames, SplitEntry
    from roadscale.networks.segmentation import load_road_model

    frames = KittiFrames(
        [SplitEntry("2011_09_26/2011_09_26_drive_0023_sync", 3)], args.shared / "data" / "kitti_raw"
    )
    image = frames.image(0)
    x = torch.rand(1, 3, 192, 640)
    rows = []
    for arch in ("resnet18", "resnet50"):
        enc, dec = build_depth_networks(arch)
        model = DepthModel(enc, dec, 192, 640, arch).eval()
        with torch.no_grad():
            rows.append(
                (f"depth: Monodepth2 {arch} @ 640x192", median_ms(lambda m=model: m.forward(x), args.repeats))
            )
    rt = load_depth_model(models / "rtmonodepth-s" / "mono_640x192")
    with torch.no_grad():
        rows.append(("depth: RT-MonoDepth-S @ 640x192", median_ms(lambda: rt.forward(x), args.repeats)))
    rows.append(
        ("depth: RT-MonoDepth-S incl. image resize", median_ms(lambda: rt.predict_depth(image), args.repeats))
    )
    depth = rt.predict_depth(image)[0]
    K = frames.calibration(0).K_for(depth.shape)
    road_ms = {}
    masks = {}
    for spec in (
        f"espnetv2:{models}/espnetv2/espnetv2_s_2.0_city_1024x512.pth",
        f"espnet:{models}/espnet_p_2_q_8.pth",
        f"adas:{models}/road-segmentation-adas-0001/road-segmentation-adas-0001.xml",
    ):
        seg = load_road_model(spec)
        road_ms[seg.name] = median_ms(lambda s=seg: s.road_mask(image), max(3, args.repeats // 3))
        masks[seg.name] = resize_mask(seg.road_mask(image), depth.shape)
        rows.append((f"road: {seg.name} @ {seg.input_size[0]}x{seg.input_size[1]}", road_ms[seg.name]))
    detector = GroundDetector()
    road_ms["ground"] = median_ms(lambda: detector.road_mask(depth, K), args.repeats)
    masks["ground"] = detector.road_mask(depth, K)
    rows.append(("road: ground detector @ 192x640", road_ms["ground"]))
    calibrator = RoadCalibrator()
    cal_ms = median_ms(lambda: calibrator.calibrate(depth, masks["espnetv2"], K), 50)
    rows.append(("calibration (RoadCalibrator.calibrate, 192x640)", cal_ms))
    print(f"CPU ms per frame, {args.threads} threads, one frame of drive 0023:")
    print("| stage | ms |")
    print("| --- | --- |")
    for name, ms in rows:
        print(f"| {name} | {ms:.1f} |")
    depth_ms = rows[0][1]
    print("\nshare of the calibration in a frame (depth = Monodepth2 ResNet-18), target < 5%:")
    print("| road source | total ms | calibration share |")
    print("| --- | --- | --- |")
    for name, ms in road_ms.items():
        total = depth_ms + ms + cal_ms
        print(f"| {name} | {total:.0f} | {100 * cal_ms / total:.1f}% |")


if __name__ == "__main__":
    main()
