"""Do the scale intervals hold on a camera far from the training camera? One distance at a time.

The synthetic world's KITTI-like camera (375x1242, 1.65 m, level, f 721.5, KITTI's principal point,
whose horizon sits 1.4 deg above the shipped network's training images' on its crop grid) changed in
one way at a time: mounted lower or higher, pitched, rolled, a longer
lens. Each variant renders the same held-out drives (seeds 360 on, the world alike and the camera
changed, so the rows differ by the camera alone; the shipped network trained on 100-107), the
shipped network predicts them in ``predict``'s defaults for it (crop framing, scale),
the ground detector finds the road with the camera's height and mounting, and each frame's 90%
interval is checked against what the LiDAR would still put on our metres, c = median(LiDAR) /
median(ours) (as ``benchmarks/cameras.py``). Per variant: the domain gap ``predict`` computes
(its warning's distances and the interval widening), coverage and median width of the intervals
as ``predict`` makes them, the median |log c| (how far our metres are), and the floor that would
have given 90% there (the widening the camera needed).

    python benchmarks/interval_domain.py [--frames 15] [--drives 2] [--root DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path
from statistics import NormalDist

import numpy as np
from cameras import crop_window, floor_for, render, score_frame

from roadscale.camera import Camera
from roadscale.ground import GroundDetector
from roadscale.networks import load_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.pretrained import shipped_model_folder
from roadscale.road_sources import GroundRoad

BASE = Camera(721.5, 721.5, 609.6, 172.9, 1242, 375, camera_height=1.65)
VARIANTS = {
    "KITTI-like (1.65 m, level, f 721.5)": BASE,
    "1.30 m": replace(BASE, camera_height=1.30),
    "2.00 m": replace(BASE, camera_height=2.00),
    "pitched 3 deg down": replace(BASE, pitch_deg=3.0),
    "pitched 3 deg up": replace(BASE, pitch_deg=-3.0),
    "rolled 3 deg": replace(BASE, roll_deg=3.0),
    "f 1082 (1.5x)": replace(BASE, fx=1082.25, fy=1082.25),
    "1.45 m": replace(BASE, camera_height=1.45),
    "1.85 m": replace(BASE, camera_height=1.85),
    "pitched 1.5 deg down": replace(BASE, pitch_deg=1.5),
    "pitched 1.5 deg up": replace(BASE, pitch_deg=-1.5),
    "rolled 6 deg": replace(BASE, roll_deg=6.0),
    "f 902 (1.25x)": replace(BASE, fx=901.9, fy=901.9),
    "1.40 m, pitched 2 deg up, f 902": replace(BASE, camera_height=1.40, pitch_deg=-2.0, fx=901.9, fy=901.9),
}
LEVEL = 0.9
Z = NormalDist().inv_cdf(0.5 + LEVEL / 2.0)


def floor_for_coverage(log_c: np.ndarray, jackknife_se: np.ndarray, level: float = LEVEL) -> float:
    """The smallest floor f with ``level`` of the frames inside z * sqrt(se^2 + f^2) (bisection)."""
    low, high = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (low + high)
        covered = np.abs(log_c) <= Z * np.sqrt(jackknife_se**2 + mid**2)
        low, high = (low, mid) if covered.mean() >= level else (mid, high)
    return high


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=15, help="frames per drive")
    parser.add_argument("--drives", type=int, default=2, help="held-out drives per variant")
    parser.add_argument("--root", type=Path, default=None, help="keep the rendered drives here")
    parser.add_argument("--framing", default="crop", help="the framing (crop: the shipped network's auto)")
    args = parser.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="roadscale-interval-domain-"))
    checkpoint = shipped_model_folder()
    model = load_depth_model(checkpoint)
    floor = floor_for(checkpoint, "scale")
    print(f"{args.drives} drives x {args.frames} frames a variant; the shipped network's floor {floor:g}\n")
    print("| camera | domain gap (predict's warning) | widening | coverage (median width) | median abs log c "
          "| floor for 90% | frames with a scale |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, camera in VARIANTS.items():
        road = GroundRoad(GroundDetector())
        pipeline = MetricDepthPipeline(model, road, camera, args.framing, interval_floor=floor)
        window = crop_window((model.height, model.width), camera)
        rows = []
        for d in range(args.drives):
            frames = render(root / f"{name}_drive{d}", 360 + d, camera, args.frames)
            rows += [score_frame(pipeline, frames.image(i), frames.ground_truth(i)[0], window)
                     for i in range(len(frames))]  # fmt: skip
        ok = [r for r in rows if r["ok"]]
        log_c = np.array([-np.log(r["ratio"]) for r in ok])
        widened = pipeline.calibrator.interval_floor  # the floor the run took for this camera
        # The interval's half-width in log scale is z * sqrt(se_jackknife^2 + floor^2): take se back.
        se_total = np.arcsinh(np.array([r["width"] for r in ok]) / 2.0) / Z  # width = 2 sinh(z se)
        jackknife = np.sqrt(np.maximum(se_total**2 - widened**2, 0.0))
        coverage = float(np.mean([r["covered"] for r in ok]))
        gap = "; ".join(d.split(" (")[0] for d in pipeline.domain_gap.differences) or "none"
        print(
            f"| {name} | {gap} | {pipeline.domain_gap.interval_widening:.2f} | {coverage:.2f} "
            f"({np.median([r['width'] for r in ok]):.0%}) | {np.median(np.abs(log_c)):.3f} | "
            f"{floor_for_coverage(log_c, jackknife):.3f} | {len(ok)}/{len(rows)} |"
        )


if __name__ == "__main__":
    main()
