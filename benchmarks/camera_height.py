"""Camera height from vehicle speed on synthetic drives of known height, and on KITTI drive 0023.

Each synthetic drive is rendered with its own camera (size, K, height 1.2-2.0 m, some pitched or
rolled) and speed; the estimate is given only the camera's K and mounting with the default
nominal height of 1.65 m (what a user who does not know the height has), the constant speed, and
the frames at 10 frames/s. Per drive: the true height (median over its frames of the synthetic
world's camera-to-road distance under the car; in brackets the distance to the plane of the true
road surface 4-30 m ahead, which is the road the camera sees), ``calibrate-height``'s homography
motion (the default) and the PnP-on-depth motion side by side, the shipped network and the ground
detector. Then KITTI drive 0023 (7 frames, OXTS speed) with RT-MonoDepth-S, against the LiDAR
ground plane of drive 0060.

    python benchmarks/camera_height.py [--frames 300] [--root /tmp/roadscale-height]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from roadscale.camera import Camera, read_camera_file
from roadscale.io import read_rgb
from roadscale.odometry import SpeedTrack, read_speed
from roadscale.odometry.speed import read_kitti_timestamps
from roadscale.pipeline import MetricDepthPipeline
from roadscale.pretrained import load_shipped_depth_model
from roadscale.road_sources import road_source_from_spec
from roadscale.runs.height import estimate_camera_height
from roadscale.synth import write_sequence

SHARED = Path(__file__).resolve().parents[2] / "shared"
KITTI = Camera(721.5, 721.5, 609.6, 172.9, 1242, 375)
DRIVES = [  # (seed, camera, metres a frame)
    (340, replace(KITTI, camera_height=1.40), 1.0),
    (341, replace(KITTI, camera_height=1.85), 0.8),
    (342, Camera(700.0, 700.0, 639.5, 359.5, 1280, 720, camera_height=1.30, pitch_deg=3.0), 1.2),
    (343, Camera(1266.0, 1266.0, 799.5, 449.5, 1600, 900, camera_height=1.55, roll_deg=2.0), 0.6),
    (344, replace(KITTI, camera_height=2.00), 1.5),
    (345, Camera(518.0, 518.0, 319.5, 239.5, 640, 480, camera_height=1.20), 1.0),
]  # fmt: skip
FPS = 10.0


def synthetic_row(root: Path, seed: int, camera: Camera, step: float, frames: int, model) -> list[str]:
    root = root / f"{camera.width}x{camera.height}_f{camera.fx:g}"  # one camera per root (KITTI layout)
    entries = write_sequence(root, seed, frames, speed=step, camera=camera)
    drive = root / entries[0].folder
    truth = [json.loads(line) for line in (drive / "truth.jsonl").read_text().splitlines()]
    true_h = float(np.median([t["camera_height"] for t in truth]))
    plane_h = float(np.median([t["window_plane_offset"] for t in truth]))
    images = sorted((drive / "image_02" / "data").glob("*.png"))
    user_camera = replace(camera, camera_height=1.65)  # the height is what is measured
    speed = SpeedTrack(np.array([0.0, frames / FPS]), np.full(2, step * FPS))
    cells = []
    for motion in ("homography", "pnp"):
        pipeline = MetricDepthPipeline(model, road_source_from_spec("ground"), user_camera)
        start = time.perf_counter()
        estimate, rows = estimate_camera_height(
            pipeline, [(p.stem, k / FPS, read_rgb(p)) for k, p in enumerate(images)], speed, motion=motion
        )
        per_pair = (time.perf_counter() - start) / max(1, len(rows))
        error = estimate.camera_height / true_h - 1
        cells += [
            f"{estimate.camera_height:.3f} ({estimate.low:.3f}-{estimate.high:.3f})",
            f"{100 * error:+.1f}%",
        ]
        if motion == "homography":
            cells.append(f"{per_pair:.2f}")
    name = f"{camera.width}x{camera.height} f {camera.fx:.0f}"
    mount = f", pitch {camera.pitch_deg:g}" if camera.pitch_deg else ""
    mount += f", roll {camera.roll_deg:g}" if camera.roll_deg else ""
    return [f"{seed} ({name}{mount}, {step:g} m a frame)", f"{true_h:.3f} ({plane_h:.3f})", *cells]


def kitti_rows() -> list[list[str]]:
    from roadscale.networks import load_depth_model
    from roadscale.networks.backends import check_backend, compile_depth_model

    drive = SHARED / "data" / "kitti_raw" / "2011_09_26" / "2011_09_26_drive_0023_sync"
    if not drive.is_dir():
        return []
    camera = read_camera_file(drive.parent / "calib_cam_to_cam.txt")
    model = compile_depth_model(load_depth_model(SHARED / "models" / "rtmonodepth-s" / "mono_640x192"),
                                check_backend("auto"))  # fmt: skip
    times = read_kitti_timestamps(drive / "image_02" / "timestamps.txt")
    images = sorted((drive / "image_02" / "data").glob("*.png"))
    frames = [(p.stem, float(times[int(p.stem)]), read_rgb(p)) for p in images]
    out = []
    espnetv2 = SHARED / "models" / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"
    roads = {"ground detector": "ground", "ESPNetv2": f"espnetv2:{espnetv2}"}
    for name, spec in roads.items():
        cells = []
        for motion in ("homography", "pnp"):
            pipeline = MetricDepthPipeline(model, road_source_from_spec(spec), camera)
            estimate, _ = estimate_camera_height(pipeline, frames, read_speed(drive / "oxts"), motion=motion)
            cells.append(f"{estimate.camera_height:.3f} ({estimate.low:.3f}-{estimate.high:.3f})")
        out.append(
            [
                f"KITTI 0023 ({len(frames)} frames, OXTS), RT-MonoDepth-S, {name}",
                "1.666 (LiDAR, 0060)",
                *cells,
            ]
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames a drive (at 10 frames/s: 30 s)")
    parser.add_argument("--root", type=Path, default=None)
    args = parser.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="roadscale-height-"))
    model = load_shipped_depth_model()
    print("| drive | true h (m) (visible road plane) | homography h (90%) | error | s a pair "
          "| PnP-on-depth h (90%) | error |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    errors = []
    for seed, camera, step in DRIVES:
        row = synthetic_row(root, seed, camera, step, args.frames, model)
        errors.append(abs(float(row[3].rstrip("%"))))  # against the height above the road under the car
        print("| " + " | ".join(row) + " |", flush=True)
    print(f"\nhomography: largest |error| {max(errors):.1f}%, median {np.median(errors):.1f}%\n")
    print("| drive | reference (m) | homography h (90%) | PnP-on-depth h (90%) |")
    print("| --- | --- | --- | --- |")
    for row in kitti_rows():
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
