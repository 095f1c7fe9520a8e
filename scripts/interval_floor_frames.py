"""The interval floor per calibration kind, measured on KITTI frames with LiDAR, and its coverage.

    python scripts/interval_floor_frames.py [--shared ../shared] [--level 0.9]

A frame's 90% interval is ``scale * exp(-+ z sqrt(se^2 + f^2))`` (``calibration.confidence``): se
the jackknife's spread over the road points, f the floor for what they cannot see. What the
interval must hold is the factor the LiDAR would still put on our metres: c = median(LiDAR) /
median(ours) over the frame's LiDAR pixels (Garg's crop, 1e-3 to 80 m). For a scale-only calibration c
is the GT-median scale over ours, as ``scripts/interval_floor.py`` measures it from `evaluate`
outputs; for scale + shift our metres are no multiple of the network's depth, and c is the one
honest measure. (Medians apart, as Monodepth2's median scaling takes them.)

RT-MonoDepth-S mono_640x192 (the official KITTI release) with the ground detector and ESPNetv2
pooled, as the scale-only floor was measured; the floor is fitted on the 16 frames of
``splits/interval_calibration.txt`` (drive 0023 left and right, two object frames) and its
coverage checked on drive 0060's 40 frames, which it never saw. Prints, per kind: the frames, the
median |log c|, the median se, the floor for ``--level``, and the coverage and median width on
both sets with that floor and with the scale-only one (``calibration.floors``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from statistics import NormalDist

import numpy as np

from roadscale.calibration.floors import interval_floor_for
from roadscale.camera import Camera
from roadscale.kitti import KittiFrames
from roadscale.kitti.split import SplitEntry, read_split_file
from roadscale.metrics import clamp_depth
from roadscale.networks.checkpoint import load_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.road_sources import road_source_from_spec

GARG = (0.40810811, 0.99189189, 0.03594771, 0.96405229)
HERE = Path(__file__).resolve().parent.parent


def _factor_and_spread(pipeline, image, gt, z: float, floor_used: float) -> tuple[float, float] | None:
    """(log c, se) of one frame, or None without a scale (see the module docstring)."""
    result = pipeline.run([image])[0]
    cal = result.calibration
    metric = result.metric_depth_at_input()
    if not cal.ok or metric is None or not np.isfinite(cal.scale_low):
        return None
    H, W = gt.shape
    mask = np.zeros(gt.shape, dtype=bool)
    mask[int(GARG[0] * H) : int(GARG[1] * H), int(GARG[2] * W) : int(GARG[3] * W)] = True
    mask &= (gt > 1e-3) & (gt < 80) & np.isfinite(metric)
    ours = clamp_depth(metric)[mask]
    c = float(np.median(gt[mask]) / np.median(ours))
    half = np.log(cal.scale_high / cal.scale_low) / (2 * z)
    return np.log(c), float(np.sqrt(max(half**2 - floor_used**2, 0.0)))


def _measure(frames: KittiFrames, model, roads: dict, kind: str, z: float, floor_used: float) -> np.ndarray:
    rows = []
    for road in roads.values():
        pipeline, camera = None, None
        for i in range(len(frames)):
            image = frames.image(i)
            K = frames.calibration(i).K
            this = Camera.from_K(K, image.shape[:2], camera_height=1.65)
            if pipeline is None or this != camera:
                camera = this
                pipeline = MetricDepthPipeline(model, road, camera, "auto", calibration=kind,
                                               interval_floor=floor_used)  # fmt: skip
            found = _factor_and_spread(pipeline, image, frames.ground_truth(i)[0], z, floor_used)
            if found is not None:
                rows.append(found)
    return np.array(rows)


def _coverage(rows: np.ndarray, z: float, floor: float) -> tuple[float, float]:
    half = z * np.sqrt(rows[:, 1] ** 2 + floor**2)
    # The width as the benchmarks give it: (high - low) / scale.
    return float(np.mean(np.abs(rows[:, 0]) <= half)), float(np.median(2 * np.sinh(half)))


def _solve(rows: np.ndarray, z: float, level: float) -> float:
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _coverage(rows, z, mid)[0] < level else (lo, mid)
    return hi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--level", type=float, default=0.9)
    args = parser.parse_args()
    z = NormalDist().inv_cdf(0.5 + args.level / 2)
    data = args.shared / "data"
    checkpoint = args.shared / "models" / "rtmonodepth-s" / "mono_640x192"
    model = load_depth_model(checkpoint)
    espnet = args.shared / "models" / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"
    roads = {
        "ground": road_source_from_spec("ground"),
        "espnetv2": road_source_from_spec(f"espnetv2:{espnet}"),
    }
    calibration = KittiFrames(read_split_file(HERE / "splits" / "interval_calibration.txt"),
                              raw_root=data / "kitti_raw", object_root=data / "kitti_object")  # fmt: skip
    check = KittiFrames([SplitEntry("2011_09_26/2011_09_26_drive_0060_sync", i) for i in range(40)],
                        raw_root=data / "kitti_raw")  # fmt: skip
    scale_floor = interval_floor_for(checkpoint).floor
    print(
        f"RT-MonoDepth-S 640x192; roads {', '.join(roads)}; level {args.level:.0%}; scale floor {scale_floor}"
    )
    print("| calibration | frames (fit / check) | median abs log c | median se | floor | fit coverage (width)"
          " | check coverage (width) | check with the scale floor |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind in ("scale", "scale+shift"):
        fit_rows = _measure(calibration, model, roads, kind, z, scale_floor)
        check_rows = _measure(check, model, roads, kind, z, scale_floor)
        floor = _solve(fit_rows, z, args.level)
        cells = [
            _coverage(fit_rows, z, floor),
            _coverage(check_rows, z, floor),
            _coverage(check_rows, z, scale_floor),
        ]
        shown = " | ".join(f"{c:.2f} ({w:.0%})" for c, w in cells)
        print(f"| {kind} | {len(fit_rows)} / {len(check_rows)} | {np.median(np.abs(fit_rows[:, 0])):.4f} | "
              f"{np.median(fit_rows[:, 1]):.4f} | {floor:.4f} | {shown} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
