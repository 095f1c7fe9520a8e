"""Peak memory of ``roadscale predict`` on a long 1080p video against a short one: streaming keeps it
bounded (the decoded video would not fit in RAM).

Writes two H.264 1080p videos of the same content (synthetic drive frames, enlarged), one
``--short`` and one ``--long`` frames long, runs ``roadscale predict`` on each in its own
process (shipped network, ground detector, ``--output-grid network``), and prints each
run's peak resident memory (the child's ru_maxrss) beside the size the decoded frames
would take in RAM.

    python benchmarks/video_memory.py [--short 150] [--long 3000]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roadscale.camera import Camera, write_camera_file
from roadscale.io.video import write_mp4
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld

CAMERA = Camera(1000.0, 1000.0, 959.5, 539.5, 1920, 1080, camera_height=1.5)


def _frames(n: int, source: list[np.ndarray]):
    import cv2

    for k in range(n):
        yield cv2.resize(source[k % len(source)], (1920, 1080), interpolation=cv2.INTER_LINEAR)


def peak_rss_of(args: list[str]) -> tuple[float, float]:
    """(peak RSS in MiB, wall seconds) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if peak < before:  # ru_maxrss is the largest child so far: run the short video first
        raise RuntimeError("run the short video first")
    return peak / 1024.0, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", type=int, default=150)
    parser.add_argument("--long", type=int, default=3000)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="roadscale-video-memory-"))
    small = CAMERA.resized((270, 480))
    world = SynthWorld(seed=330, camera_height=CAMERA.camera_height)
    source = [world.render(k, small.size, small.K, lidar=False).rgb for k in range(30)]
    print("| video | frames | decoded size in RAM | predict peak RSS | wall s | frames/s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, n in (("short", args.short), ("long", args.long)):
        video = work / f"{label}.mp4"
        write_mp4(video, _frames(n, source), fps=30.0)
        write_camera_file(video.with_suffix(".yaml"), CAMERA)
        model = str(shipped_model_folder())
        out = str(work / f"out_{label}")
        cmd = [sys.executable, "-m", "roadscale", "predict", str(video), "--depth-model", model, "-o", out,
               "--output-grid", "network"]  # fmt: skip
        peak, seconds = peak_rss_of(cmd)
        ram = n * 1920 * 1080 * 3 / 2**30
        print(f"| {label} 1080p | {n} | {ram:.1f} GiB | {peak:.0f} MiB | {seconds:.0f} | {n / seconds:.1f} |")


if __name__ == "__main__":
    main()
