"""What `roadscale adapt` costs on a long drive: a 10-minute 1080p 30 fps video, RT-MonoDepth-S.

The video: synthetic frames at 1920x1080 (100 rendered at 960x540, 0.5 m apart, upscaled, played
forward again and again: the decoder reads all 18,000 at 1080p), H.264. `roadscale adapt` runs on
it as a user would (its defaults: every 3rd frame, 1,000 targets, the ground detector), in a
process of its own, with a budget of
``--steps`` steps; its peak memory is the child process's maximum resident set. The wall time at
the default budget is then the preparation (reading, framing, the targets' network and road
passes, writing) plus the 40-minute training budget plus the closing spread pass and the
checkpoint, each measured here.

    python benchmarks/adapt_cost.py [--minutes-of-video 10] [--steps 20] [--root DIR]
        [--depth-model ../shared/models/rtmonodepth-s/mono_640x192]
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roadscale.adapt.run import DEFAULT_MINUTES
from roadscale.camera import Camera, write_camera_file
from roadscale.synth import SynthWorld

SIZE = (1080, 1920)
FPS = 30
CAMERA = Camera(1400.0, 1400.0, 959.5, 539.5, SIZE[1], SIZE[0], camera_height=1.5)


def make_video(path: Path, seconds: float, unique: int = 100) -> int:
    """An H.264 MP4 of ``seconds`` at FPS: ``unique`` frames (0.5 m apart) rendered at half the size
    (a 1080p frame takes the renderer seconds), upscaled, looped."""
    import av
    import cv2

    world = SynthWorld(seed=341, speed=0.5, camera_height=CAMERA.camera_height)
    half = CAMERA.resized((SIZE[0] // 2, SIZE[1] // 2))
    frames = [
        cv2.resize(
            world.render(k, half.size, half.K, lidar=False).rgb, SIZE[::-1], interpolation=cv2.INTER_LINEAR
        )
        for k in range(unique)
    ]
    total = int(seconds * FPS)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=FPS)
        stream.width, stream.height, stream.pix_fmt = SIZE[1], SIZE[0], "yuv420p"
        stream.options = {"preset": "ultrafast", "crf": "20"}
        for k in range(total):
            frame = av.VideoFrame.from_ndarray(frames[k % unique], format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes-of-video", type=float, default=10.0)
    parser.add_argument("--steps", type=int, default=20, help="training steps measured")
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--depth-model", default=str(Path(__file__).resolve().parents[2] / "shared" / "models"
                                                     / "rtmonodepth-s" / "mono_640x192"))  # fmt: skip
    args = parser.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="roadscale-adapt-cost-"))
    root.mkdir(parents=True, exist_ok=True)
    video = root / "drive.mp4"
    if not video.is_file():
        start = time.perf_counter()
        frames = make_video(video, args.minutes_of_video * 60)
        print(f"video: {frames} frames of {SIZE[1]}x{SIZE[0]} in {time.perf_counter() - start:.0f} s "
              f"({video.stat().st_size / 1e6:.0f} MB)")  # fmt: skip
    write_camera_file(root / "cam.yaml", CAMERA)
    out = root / "adapted"
    command = [sys.executable, "-m", "roadscale", "adapt", str(video), "--camera", str(root / "cam.yaml"),
               "--depth-model", args.depth_model, "--pose-warmup", "300", "--steps", str(args.steps),
               "-o", str(out)]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # kB on Linux
    log = list(csv.DictReader(open(out / "work" / "train" / "log.csv")))
    train_s = float(log[-1]["seconds"])
    per_step = train_s / int(log[-1]["step"])
    record = json.loads((out / "adapted.json").read_text())
    rest = wall - train_s
    print("\n| measure | value |\n| --- | --- |")
    print(f"| frames read | {record['frames']['frames']} |")
    print(
        f"| training targets (left out: still) | {record['frames']['samples']} "
        f"({record['frames']['still']}) |"
    )
    print(f"| wall time of this run ({args.steps} steps) | {wall / 60:.1f} min |")
    print(f"| of which training | {train_s / 60:.1f} min ({per_step:.2f} s a step, batch 4) |")
    print(f"| preparation, closing spread pass, checkpoint | {rest / 60:.1f} min |")
    print(
        f"| at the default budget ({DEFAULT_MINUTES:g} min of training) | "
        f"{(rest / 60 + DEFAULT_MINUTES):.1f} min |"
    )
    print(f"| peak resident memory (the adapt process) | {peak:.0f} MiB |")
    print(f"| steps in the default budget | about {DEFAULT_MINUTES * 60 / per_step:.0f} |")


if __name__ == "__main__":
    main()
