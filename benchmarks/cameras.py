"""Four cameras in the synthetic world: crop, squash and focal, and why one scale does not transfer.

Each camera renders four held-out drives of its own (seeds 320-335: the shipped network trained on
seeds 100-107 at Monodepth2's KITTI K), and the shipped network predicts every frame framed
three ways (``--framing crop``, the shipped network's ``auto``; ``squash``; ``focal``). Road:
the segmentation-free ground detector with the camera's height and mounting pitch (no LiDAR).
Ground truth: the synthetic 64-beam LiDAR at the image's own resolution (1e-3 < d < 80 m), on
the pixels inside the crop window (the pixels every framing predicts), the prediction resized
through its disparity.

Per camera and framing: the GT-median row's Abs Rel (per-frame LiDAR median scaling),
ours (the road scale), our scale / the GT-median scale per frame (median and IQR), and
"one KITTI scale": the median GT-median scale of the KITTI-like camera (crop) applied to
every frame of that camera.

    python benchmarks/cameras.py [--frames 20] [--drives 4] [--root /tmp/roadscale-cameras]
                                 [--depth-model CHECKPOINT_FOLDER] [--framings crop,squash,focal]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from roadscale.calibration.floors import resolve_interval
from roadscale.calibration.result import CalibrationKind
from roadscale.camera import Camera, Framing
from roadscale.ground import GroundDetector
from roadscale.kitti import KittiFrames
from roadscale.kitti.split import read_split_file
from roadscale.metrics import clamp_depth, evaluate_metric, evaluate_scaled, median_scale
from roadscale.networks import load_depth_model
from roadscale.networks.layers import disp_to_depth
from roadscale.pipeline import MetricDepthPipeline
from roadscale.pretrained import shipped_model_folder
from roadscale.road_sources import GroundRoad
from roadscale.synth import write_sequence

CAMERAS = {
    "KITTI-like 375x1242": Camera(721.5, 721.5, 609.6, 172.9, 1242, 375, camera_height=1.65),
    "900x1600 f 1266 h 1.50": Camera(1266.0, 1266.0, 799.5, 449.5, 1600, 900, camera_height=1.50),
    "1216x1936 f 2170 h 1.40": Camera(2170.0, 2170.0, 967.5, 607.5, 1936, 1216, camera_height=1.40),
    "720x1280 f 700 h 1.30 pitch 3": Camera(
        700.0, 700.0, 639.5, 359.5, 1280, 720, camera_height=1.30, pitch_deg=3.0
    ),  # fmt: skip
}


def render(root: Path, seed: int, camera: Camera, frames: int) -> KittiFrames:
    split = root / "splits" / f"synth_{seed:04d}.txt"
    if not split.is_file():
        write_sequence(root, seed, frames, camera=camera)
    return KittiFrames(read_split_file(split)[:frames], raw_root=root)


def crop_window(grid: tuple[int, int], camera: Camera) -> np.ndarray:
    """(H, W) bool: the pixels ``--framing crop`` shows a network of input size ``grid`` (every
    framing predicts them: the pixels the benchmarks score)."""
    r0, r1, c0, c1 = Framing(grid, "crop").view(camera).part
    window = np.zeros(camera.size, dtype=bool)
    window[r0:r1, c0:c1] = True
    return window


def score_frame(pipeline: MetricDepthPipeline, image: np.ndarray, gt: np.ndarray, window: np.ndarray) -> dict:
    """One frame through ``pipeline``, scored against ``gt`` (metres, 0 = none) on ``window``'s pixels:
    the GT-median scale and Abs Rel, and with a road scale, ours."""
    result = pipeline.run([image])[0]
    scaled_disp = disp_to_depth(result.disparity.astype(np.float64))[0].astype(np.float32)
    with np.errstate(divide="ignore"):
        pred = 1.0 / result.view.to_image(scaled_disp)
    mask = (gt > 1e-3) & (gt < 80) & window & np.isfinite(pred)
    gt_scale = median_scale(gt, pred, mask)
    row = {"gt_scale": gt_scale, "gt_median": evaluate_scaled(gt, pred, gt_scale, mask).abs_rel,
           "ok": result.calibration.ok, "pred": pred, "gt": gt, "mask": mask}  # fmt: skip
    if result.calibration.ok:
        metric = clamp_depth(result.calibration.metric_depth(pred))
        row["scale"] = result.calibration.scale
        row["ours"] = evaluate_metric(gt, metric, mask).abs_rel
        # median(ours) / median(LiDAR): for a scale-only calibration, our scale / the GT-median scale
        row["ratio"] = float(np.median(metric[mask]) / np.median(gt[mask]))
        # The interval holds the factor the LiDAR would still put on our metres, median(LiDAR) /
        # median(ours): for a scale-only calibration the GT-median scale over ours, and for scale +
        # shift, whose metres are no multiple of the network's depth, the one honest measure.
        cal = result.calibration
        row["covered"] = cal.scale_low / cal.scale <= 1.0 / row["ratio"] <= cal.scale_high / cal.scale
        row["width"] = (
            result.calibration.scale_high - result.calibration.scale_low
        ) / result.calibration.scale
    return row


def summarise(rows: list[dict]) -> str:
    """The table cells every framing benchmark prints: GT-median Abs Rel | ours | ours / GT-median |
    median(ours) / median(LiDAR) per frame, median (IQR) (for a scale: our scale / the GT-median
    scale) | the scale interval's coverage of median(LiDAR) / median(ours) (median width) | frames with a
    scale."""
    ok = [r for r in rows if r["ok"]]
    gt_med = float(np.mean([r["gt_median"] for r in rows]))
    ours = float(np.mean([r["ours"] for r in ok])) if ok else float("nan")
    gt_med_ok = float(np.mean([r["gt_median"] for r in ok])) if ok else float("nan")
    ratio = np.array([r["ratio"] for r in ok])
    q1, q2, q3 = np.percentile(ratio, [25, 50, 75]) if len(ratio) else (np.nan,) * 3
    coverage = float(np.mean([r["covered"] for r in ok])) if ok else float("nan")
    width = float(np.median([r["width"] for r in ok])) if ok else float("nan")
    return (f"{gt_med:.4f} | {ours:.4f} | {ours / gt_med_ok:.3f}x | {q2:.3f} ({q1:.3f}-{q3:.3f}) | "
            f"{coverage:.2f} ({width:.0%}) | {len(ok)}/{len(rows)}")  # fmt: skip


def floor_for(checkpoint: Path, calibration: str) -> float:
    """The interval floor ``predict`` takes for this network and calibration (``calibration.floors``)."""
    return resolve_interval(checkpoint, None, CalibrationKind(calibration))[0]


def evaluate(
    frames: KittiFrames, camera: Camera, model, framing: str, window, calibration: str, floor: float
) -> list[dict]:
    pipeline = MetricDepthPipeline(
        model, GroundRoad(GroundDetector()), camera, framing, calibration=calibration, interval_floor=floor
    )
    return [
        score_frame(pipeline, frames.image(i), frames.ground_truth(i)[0], window) for i in range(len(frames))
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20, help="frames per drive")
    parser.add_argument("--drives", type=int, default=4, help="held-out drives per camera")
    parser.add_argument("--root", type=Path, default=None, help="keep the rendered drives here")
    parser.add_argument("--depth-model", type=Path, default=None, help="checkpoint folder (default: shipped)")
    parser.add_argument("--framings", default="crop,squash,focal", help="comma-separated; crop first")
    parser.add_argument("--calibrations", default="scale,scale+shift", help="comma-separated kinds")
    args = parser.parse_args()
    root_dir = args.root or Path(tempfile.mkdtemp(prefix="roadscale-cameras-"))
    checkpoint = args.depth_model or shipped_model_folder()
    model = load_depth_model(checkpoint)
    framings = args.framings.split(",")
    calibrations = args.calibrations.split(",")
    if framings[0] != "crop":
        parser.error("--framings must start with crop (the one-KITTI-scale row is crop's)")
    results = {}
    for k, (name, camera) in enumerate(CAMERAS.items()):
        window = crop_window((model.height, model.width), camera)
        results[name] = {(f, c): [] for f in framings for c in calibrations}
        for d in range(args.drives):
            seed = 320 + args.drives * k + d
            frames = render(root_dir / f"camera{k}_drive{d}", seed, camera, args.frames)
            for framing, calibration in results[name]:
                results[name][framing, calibration] += evaluate(
                    frames, camera, model, framing, window, calibration, floor_for(checkpoint, calibration)
                )
    kitti_scale = float(
        np.median([r["gt_scale"] for r in results[next(iter(CAMERAS))]["crop", calibrations[0]]])
    )
    print(f"{args.drives} drives x {args.frames} frames a camera; one KITTI scale = {kitti_scale:.3f} "
          "(KITTI-like camera, crop)\n")  # fmt: skip
    print(
        "| camera | framing | calibration | GT-median Abs Rel | ours Abs Rel | ours / GT-median | "
        "median(ours) / median(LiDAR): median (IQR) | interval coverage (width) | frames with a scale | "
        "one KITTI scale: "
        "Abs Rel | KITTI scale / GT-median |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, by_framing in results.items():
        for (framing, calibration), rows in by_framing.items():
            one = float(np.mean([evaluate_scaled(r["gt"], r["pred"], kitti_scale, r["mask"]).abs_rel
                                 for r in rows]))  # fmt: skip
            transfer = float(np.median([kitti_scale / r["gt_scale"] for r in rows]))
            print(f"| {name} | {framing} | {calibration} | {summarise(rows)} | {one:.3f} | {transfer:.3f} |")


if __name__ == "__main__":
    main()
