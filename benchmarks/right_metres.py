"""Right metres on any camera: one table over every camera the benchmarks have, per framing and calibration.

- Synthetic cameras (``benchmarks/cameras.py``'s four, and a near-square narrow lens, 2464x2056 at
  f 3894, 1.55 m up): held-out drives of the synthetic world, the shipped network (it trained on
  that world), the ground detector, the world's 64-beam LiDAR as ground truth.
- Real KITTI frames cut to narrower lenses (``benchmarks/real_framing.py``: the whole 1242 columns,
  900, 667 and 500 about the principal point, KITTI's focal kept), RT-MonoDepth-S (it trained on
  KITTI), the ground detector and road-segmentation-adas, KITTI's LiDAR as ground truth.

Per camera, framing and calibration: the GT-median row's Abs Rel, ours, ours / GT-median,
median(ours) / median(LiDAR) per frame (median and IQR; for a scale-only calibration our scale over
the GT-median scale), the 90% interval's coverage of median(LiDAR) / median(ours) and its median
width, frames with a scale. **Bold** marks ``predict``'s defaults for that network (``--framing
auto``, ``--calibration auto``). Then, per camera and road, the defaults against the issue's
targets: ours within 1.05x the GT-median row, our metres within 5% of the LiDAR's (median ratio),
the default framing within 3% of the best framing's Abs Rel, coverage 85-95%.

    python benchmarks/right_metres.py [--shared ../shared] [--drives 2] [--frames 10] [--root DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from cameras import CAMERAS, crop_window, floor_for, render, score_frame, summarise
from real_framing import CUTS, cut, frames_of

from roadscale.calibration.result import resolve_calibration
from roadscale.camera import Camera, Framing
from roadscale.ground import GroundDetector
from roadscale.networks import load_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.pretrained import shipped_model_folder
from roadscale.road_sources import GroundRoad, road_source_from_spec

SYNTHETIC = {
    **CAMERAS,
    "2464x2056 f 3894 h 1.55 (near-square, narrow)": Camera(
        3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056, camera_height=1.55
    ),
}
FRAMINGS = ("crop", "focal", "pad")
CALIBRATIONS = ("scale", "scale+shift")


def defaults(model, camera: Camera) -> tuple[str, str]:
    """``predict``'s framing and calibration for this network and camera (``auto`` resolved)."""
    framing = Framing((model.height, model.width), "auto").view(camera).mode
    return framing, str(resolve_calibration("auto", model.width))


def numbers(rows: list[dict]) -> dict:
    """The figures the targets are checked on: Abs Rel ours and GT-median (frames with a scale),
    the median of median(ours) / median(LiDAR), coverage."""
    ok = [r for r in rows if r["ok"]]
    if not ok:
        return {"ours": np.nan, "gt": np.nan, "ratio": np.nan, "coverage": np.nan}
    return {
        "ours": float(np.mean([r["ours"] for r in ok])),
        "gt": float(np.mean([r["gt_median"] for r in ok])),
        "ratio": float(np.median([r["ratio"] for r in ok])),
        "coverage": float(np.mean([r["covered"] for r in ok])),
    }


def table_rows(label: str, road: str, results: dict, default: tuple[str, str]) -> list[str]:
    lines = []
    for (framing, calibration), rows in results.items():
        mark = "**" if (framing, calibration) == default else ""
        lines.append(f"| {mark}{label}{mark} | {road} | {mark}{framing}{mark} | {mark}{calibration}{mark} | "
                     f"{summarise(rows)} |")  # fmt: skip
    return lines


def target_row(label: str, road: str, results: dict, default: tuple[str, str]) -> str:
    chosen = numbers(results[default])
    best = min(numbers(rows)["ours"] for (f, c), rows in results.items() if c == default[1])
    checks = (
        chosen["ours"] / chosen["gt"] <= 1.05,
        abs(chosen["ratio"] - 1.0) <= 0.05,
        chosen["ours"] <= 1.03 * best,
        0.85 <= chosen["coverage"] <= 0.95,
    )
    cells = (
        f"{chosen['ours'] / chosen['gt']:.3f}x",
        f"{chosen['ratio']:.3f}",
        f"{chosen['ours'] / best:.3f}x",
        f"{chosen['coverage']:.2f}",
    )
    marked = " | ".join(f"{c} {'yes' if ok else 'no'}" for c, ok in zip(cells, checks, strict=True))
    return f"| {label} | {road} | {default[0]}, {default[1]} | {marked} |"


def synthetic(root: Path, drives: int, frames: int) -> tuple[list[str], list[str]]:
    checkpoint = shipped_model_folder()
    model = load_depth_model(checkpoint)
    lines, targets = [], []
    for k, (name, camera) in enumerate(SYNTHETIC.items()):
        default = defaults(model, camera)
        window = crop_window((model.height, model.width), camera)
        results: dict = {(f, c): [] for f in FRAMINGS for c in CALIBRATIONS}
        for d in range(drives):
            drive = render(root / f"camera{k}_drive{d}", 320 + 4 * k + d, camera, frames)
            for framing, calibration in results:
                pipeline = MetricDepthPipeline(
                    model, GroundRoad(GroundDetector()), camera, framing, calibration=calibration,
                    interval_floor=floor_for(checkpoint, calibration),
                )  # fmt: skip
                results[framing, calibration] += [
                    score_frame(pipeline, drive.image(i), drive.ground_truth(i)[0], window)
                    for i in range(len(drive))
                ]
        label = f"synthetic {name}"
        lines += table_rows(label, "ground", results, default)
        targets.append(target_row(label, "ground", results, default))
        print(f"({label}: done)", flush=True)
    return lines, targets


def real(shared: Path) -> tuple[list[str], list[str]]:
    frames = frames_of(shared)
    checkpoint = shared / "models" / "rtmonodepth-s" / "mono_640x192"
    model = load_depth_model(checkpoint)
    adas = shared / "models" / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    roads = {"ground": road_source_from_spec("ground"), "adas": road_source_from_spec(f"adas:{adas}")}
    lines, targets = [], []
    for name, width in CUTS.items():
        cuts = [cut(frames, i, width) for i in range(len(frames))]
        for road_name, road in roads.items():
            results: dict = {(f, c): [] for f in FRAMINGS for c in CALIBRATIONS}
            for framing, calibration in results:
                pipeline, window = None, None
                for image, camera, gt in cuts:
                    if pipeline is None or pipeline.camera != camera:
                        pipeline = MetricDepthPipeline(
                            model, road, camera, framing, calibration=calibration,
                            interval_floor=floor_for(checkpoint, calibration),
                        )  # fmt: skip
                        window = crop_window((model.height, model.width), camera)
                    results[framing, calibration].append(score_frame(pipeline, image, gt, window))
            default = defaults(model, cuts[0][1])
            label = f"KITTI {name}"
            lines += table_rows(label, road_name, results, default)
            targets.append(target_row(label, road_name, results, default))
            print(f"({label}, {road_name}: done)", flush=True)
    return lines, targets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--drives", type=int, default=2, help="held-out synthetic drives per camera")
    parser.add_argument("--frames", type=int, default=10, help="frames per synthetic drive")
    parser.add_argument("--root", type=Path, default=None, help="keep the rendered drives here")
    args = parser.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="roadscale-right-metres-"))
    lines, targets = synthetic(root, args.drives, args.frames)
    more, more_targets = real(args.shared)
    print(f"\nsynthetic: {args.drives} drives x {args.frames} frames a camera, the shipped network; "
          "real: drive 0060's 40 and drive 0023's 7 frames, RT-MonoDepth-S\n")  # fmt: skip
    print(
        "| camera | road | framing | calibration | GT-median Abs Rel | ours Abs Rel | ours / GT-median | "
        "median(ours) / median(LiDAR): median (IQR) | interval coverage (width) | frames with a scale |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(lines + more))
    print("\nThe defaults against the targets (ours / GT-median <= 1.05x; median(ours) / median(LiDAR) "
          "within 5%; the default framing within 3% of the best; coverage 0.85-0.95):\n")  # fmt: skip
    print("| camera | road | defaults | ours / GT-median | median(ours) / median(LiDAR) | "
          "Abs Rel / best framing's | coverage |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(targets + more_targets))


if __name__ == "__main__":
    main()
