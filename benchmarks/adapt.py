"""Where `roadscale adapt` helps and where it hurts: adapt on one drive of a camera, score on others.

The camera: the synthetic world's KITTI-like camera mounted at 1.30 m instead of the 1.65 m the
shipped network was trained at (docs/cameras.md: its own GT-median Abs Rel 0.163 -> 0.297 there).
`roadscale adapt` (a real process: its defaults but the budget, `--pose-warmup 100`, the
shipped network's `--framing crop` and the camera's height) learns from one drive of
that camera (seed 340), with and without the road term; the network before and after is scored on
four other drives of the same camera (seeds 320-323, as docs/cameras.md) and, for what adaptation
costs the original camera, on the same drives at 1.65 m. Scoring is benchmarks/cameras.py's
(crop framing, the ground detector, LiDAR ground truth in the crop window).

Rows: GT-median Abs Rel, ours (the road scale), ours / GT-median, the road scale's spread over the
test drives (IQR / median), and the adaptation's wall minutes on this machine.

    python benchmarks/adapt.py [--minutes 8] [--frames 20] [--train-frames 200] [--root DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from cameras import CAMERAS, crop_window, evaluate, render, summarise

from roadscale.networks import load_depth_model
from roadscale.pretrained import shipped_model_folder

LOW = dataclasses.replace(CAMERAS["KITTI-like 375x1242"], camera_height=1.30)
NOMINAL = CAMERAS["KITTI-like 375x1242"]


def adapt(drive: Path, out: Path, minutes: float, road_weight: float) -> float:
    """`roadscale adapt` on ``drive``; its wall minutes."""
    start = time.perf_counter()
    command = [sys.executable, "-m", "roadscale", "adapt", str(drive), "--depth-model", "shipped",
               "--pose-warmup", "100", "--minutes", str(minutes), "--road-weight", str(road_weight),
               "--framing", "crop", "--camera-height", str(LOW.camera_height), "-o", str(out)]  # fmt: skip
    if not (out / "adapted.json").is_file():
        subprocess.run(command, check=True)
    return (time.perf_counter() - start) / 60.0


def spread(rows: list[dict]) -> float:
    scales = [r["scale"] for r in rows if r["ok"]]
    if not scales:
        return float("nan")
    q1, q2, q3 = np.percentile(scales, [25, 50, 75])
    return float((q3 - q1) / q2)


def score(checkpoint: Path, camera, root: Path, frames: int, tag: str) -> list[dict]:
    model = load_depth_model(checkpoint)
    window = crop_window((model.height, model.width), camera)
    rows = []
    for d in range(4):
        drive = render(root / f"{tag}_drive{d}", 320 + d, camera, frames)
        rows += evaluate(drive, camera, model, "crop", window, "scale", 0.056)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=8.0, help="each adaptation's budget")
    parser.add_argument("--frames", type=int, default=20, help="frames of each test drive")
    parser.add_argument("--train-frames", type=int, default=200, help="frames of the drive adapted on")
    parser.add_argument("--root", type=Path, default=None, help="keep drives and checkpoints here")
    args = parser.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="roadscale-adapt-"))
    train = root / "train"
    render(train, 340, LOW, args.train_frames)
    drive = next(train.glob("*/*_drive_0340_sync"))
    checkpoints = {"before (shipped)": (shipped_model_folder(), 0.0)}
    for name, weight in (("after, no road term", 0.0), ("after, road term 0.1", 0.1)):
        out = root / name.split(",")[1].strip().replace(" ", "_")
        checkpoints[name] = (out, adapt(drive, out, args.minutes, weight))
    print(f"adapted on {args.train_frames} frames of seed 340 at 1.30 m; scored on seeds 320-323, "
          f"{args.frames} frames each\n")  # fmt: skip
    print("| network | camera | GT-median Abs Rel | ours | ours / GT-median | median(ours)/median(LiDAR) "
          "(IQR) | coverage (width) | frames | road scale spread | adapt minutes |")  # fmt: skip
    print("| --- " * 10 + "|")
    for name, (checkpoint, minutes) in checkpoints.items():
        for camera, tag in ((LOW, "h130"), (NOMINAL, "h165")):
            rows = score(checkpoint, camera, root, args.frames, tag)
            print(f"| {name} | {camera.camera_height:.2f} m | {summarise(rows)} | {spread(rows):.1%} | "
                  f"{minutes:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
