"""A dashcam that sees its own bonnet: real KITTI frames with a bonnet painted over their bottom rows.

Dashcams are mounted behind the windscreen and most see the car's bonnet (hood) along the bottom
of the frame: a smooth dark surface with the sky's reflection along its edge, closer than any
road. This benchmark paints one over the 47 real KITTI frames with LiDAR in ../shared (its edge
at 80% of the height in the middle, 92% at the sides) and compares, per framing and road source:

- clean: the unpainted frame (what the camera would see without a bonnet);
- bonnet: the painted frame, the camera as it is (the network and the road source see the bonnet);
- bonnet_row: the painted frame with ``Camera(bonnet_row=...)`` at the bonnet's top row (the rows
  from it down are framed out, never road, no depth).

Scored on the LiDAR pixels inside Garg's crop and above the bonnet (the pixels all three
predict). The network is KITTI's RT-MonoDepth-S (640x192).

    python benchmarks/bonnet.py [--shared ../shared] [--framings focal,crop] [--roads adas,ground]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from cameras import score_frame, summarise
from real_framing import cut, frames_of

from roadscale.ground import GroundDetector
from roadscale.networks.checkpoint import load_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.road_sources import GroundRoad, road_source_from_spec


def paint_bonnet(image: np.ndarray, seed: int = 0) -> tuple[np.ndarray, int]:
    """(H, W, 3) uint8 with a bonnet over the bottom rows, and the bonnet's top row.

    The edge is a parabola (highest, 80% of the height, in the middle); the paint is dark grey,
    lighter towards the camera, with sensor noise and a band of reflected sky along the edge."""
    H, W = image.shape[:2]
    rng = np.random.default_rng(seed)
    x = (np.arange(W) - W / 2) / (W / 2)
    edge = (0.80 * H + 0.12 * H * x**2).astype(int)
    rows = np.arange(H)[:, None]
    below = rows >= edge[None, :]
    depth_in = (rows - edge[None, :]) / np.maximum(H - edge[None, :], 1)
    paint = (60.0 + 50.0 * depth_in)[..., None] * np.array([0.9, 0.92, 1.0])
    paint = np.where(
        ((rows - edge[None, :]) < 6)[..., None], 0.5 * paint + 0.5 * np.array([200, 205, 215]), paint
    )
    paint = paint + rng.normal(0.0, 2.0, paint.shape)
    out = np.where(below[..., None], paint, image.astype(np.float64))
    return np.clip(out, 0, 255).astype(np.uint8), int(edge.min())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--framings", default="focal,crop")
    parser.add_argument("--roads", default="adas,ground")
    args = parser.parse_args()
    frames = frames_of(args.shared)
    model = load_depth_model(args.shared / "models" / "rtmonodepth-s" / "mono_640x192")
    adas = args.shared / "models" / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    roads = {
        "adas": lambda: road_source_from_spec(f"adas:{adas}"),
        "ground": lambda: GroundRoad(GroundDetector()),
    }
    data = []
    for i in range(len(frames)):
        image, camera, gt = cut(frames, i, None)
        painted, top = paint_bonnet(image, seed=i)
        gt = gt.copy()
        gt[top:] = 0.0  # the pixels every condition predicts
        data.append((image, painted, camera, top, gt))
    print(f"{len(frames)} real KITTI frames, a bonnet from row {data[0][3]} down; RT-MonoDepth-S 640x192\n")
    print("| road | framing | input | GT-median Abs Rel | ours Abs Rel | ours / GT-median | "
          "our scale / GT-median scale: median (IQR) | frames with a scale |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    window = np.ones(data[0][0].shape[:2], dtype=bool)
    for road_name in args.roads.split(","):
        road = roads[road_name]()
        for framing in args.framings.split(","):
            for condition in ("clean", "bonnet", "bonnet_row"):
                rows, pipelines = [], {}
                for image, painted, camera, top, gt in data:
                    if condition == "bonnet_row":
                        camera = replace(camera, bonnet_row=top)
                    if camera not in pipelines:
                        pipelines[camera] = MetricDepthPipeline(model, road, camera, framing)
                    shown = image if condition == "clean" else painted
                    rows.append(score_frame(pipelines[camera], shown, gt, window))
                print(f"| {road_name} | {framing} | {condition} | {summarise(rows)} |", flush=True)


if __name__ == "__main__":
    main()
