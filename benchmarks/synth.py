"""Synthetic world rendering: frames per second at 192x640 and peak memory.

Renders a sequence and writes it in the KITTI layout (PNG, .npy, .npz), as
`roadscale synth` does, with one process and with every core; reports frames
per second and the peak resident memory of the largest process.

    python benchmarks/synth.py [--frames 60]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time

from roadscale.synth import SynthWorld, write_sequence


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    world = SynthWorld(seed=0)
    world.render(0)
    start = time.perf_counter()
    for k in range(1, 21):
        world.render(k)
    render_only = 20 / (time.perf_counter() - start)
    rows = [("render only, 1 process", render_only)]
    for workers in (1, os.cpu_count() or 1):
        with tempfile.TemporaryDirectory() as root:
            start = time.perf_counter()
            write_sequence(root, seed=0, frames=args.frames, workers=workers)
            rows.append(
                (f"render + write, {workers} process(es)", args.frames / (time.perf_counter() - start))
            )
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"synthetic world at 192x640, {args.frames} frames, {os.cpu_count()} cores:")
    print("| run | frames per second |")
    print("| --- | --- |")
    for name, fps in rows:
        print(f"| {name} | {fps:.1f} |")
    print(f"\npeak memory: {own:.0f} MB (main process), {children:.0f} MB (largest worker); target < 1 GB")


if __name__ == "__main__":
    main()
