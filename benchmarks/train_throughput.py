"""Training throughput: samples per second of the recipe on this machine (one process).

Renders a short synthetic drive, then times training steps (forward, the
recipe's losses at every scale, backward, Adam) after two warm-up steps, for
the depth architectures at the given resolution, with the ResNet-18 pose network.

    python benchmarks/train_throughput.py [--height 96 --width 320 --batch-size 8 --steps 10]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from roadscale.synth import write_sequence
from roadscale.training import TrainConfig, Trainer, compute_losses


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--archs", default="rtmonodepth-s,resnet18")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as root:
        write_sequence(root, seed=1, frames=args.batch_size + 2, shape=(192, 640), workers=1)
        for arch in args.archs.split(","):
            config = TrainConfig(
                data_path=root, split=f"{root}/splits/synth_0001.txt", out=f"{root}/run", arch=arch,
                height=args.height, width=args.width, batch_size=args.batch_size,
            )  # fmt: skip
            trainer = Trainer(config)
            batch = torch.utils.data.default_collate([trainer.dataset[i] for i in range(args.batch_size)])
            times = []
            for step in range(args.steps + 2):
                start = time.perf_counter()
                disparities, poses = trainer.system(batch)
                loss = compute_losses(batch, disparities, poses, config)["loss"]
                trainer.optimizer.zero_grad()
                loss.backward()
                trainer.optimizer.step()
                if step >= 2:
                    times.append(time.perf_counter() - start)
            per_step = sum(times) / len(times)
            rows.append((arch, per_step, args.batch_size / per_step))
    print(f"training throughput at {args.height}x{args.width}, batch {args.batch_size}, "
          f"{torch.get_num_threads()} threads, pose ResNet-18:")  # fmt: skip
    print("| depth network | s per step | samples per second |")
    print("| --- | --- | --- |")
    for arch, per_step, rate in rows:
        print(f"| {arch} | {per_step:.2f} | {rate:.1f} |")


if __name__ == "__main__":
    main()
