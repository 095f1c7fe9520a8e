"""Peak memory of ``roadscale predict`` on a long ROS 2 bag against a short one: the bag is read one
message at a time, so the peak does not grow with the drive.

Writes two ROS 2 MCAP bags of the same content (synthetic drive frames at 1242x375 as JPEG
``CompressedImage``, with a ``CameraInfo``; ``roadscale.io.bag.write_image_bag``), ``--short`` and
``--long`` frames long, runs ``roadscale predict BAG`` on each in its own process (shipped
network, ground detector, ``--outputs none``), and prints each run's peak resident memory (the
child's ru_maxrss) beside the size its decoded frames would take in RAM.

    python benchmarks/bag_memory.py [--short 100] [--long 2000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from video_memory import peak_rss_of

from roadscale.camera import Camera
from roadscale.io.bag import write_image_bag
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld

CAMERA = Camera(721.5, 721.5, 609.6, 172.9, 1242, 375, camera_height=1.65)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", type=int, default=100)
    parser.add_argument("--long", type=int, default=2000)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="roadscale-bag-memory-"))
    world = SynthWorld(seed=331, camera_height=CAMERA.camera_height)
    source = [world.render(k, CAMERA.size, CAMERA.K, lidar=False).rgb for k in range(20)]
    print("| bag (MCAP, JPEG 1242x375) | frames | on disk | decoded size in RAM | predict peak RSS | wall s "
          "| frames/s |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, n in (("short", args.short), ("long", args.long)):
        frames = (source[k % len(source)] for k in range(n))
        bag = write_image_bag(work / label, frames, CAMERA.K, kind="mcap", encoding="jpeg")
        disk = sum(p.stat().st_size for p in bag.rglob("*") if p.is_file()) / 2**20
        model = str(shipped_model_folder())
        cmd = [sys.executable, "-m", "roadscale", "predict", str(bag), "--depth-model", model,
               "--outputs", "none", "-o", str(work / f"out_{label}")]  # fmt: skip
        peak, seconds = peak_rss_of(cmd)
        ram = n * CAMERA.width * CAMERA.height * 3 / 2**30
        cells = f"{disk:.0f} MiB | {ram:.2f} GiB | {peak:.0f} MiB | {seconds:.0f} | {n / seconds:.1f}"
        print(f"| {label} | {n} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
