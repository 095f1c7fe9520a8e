"""A full evaluation of a 697-frame split (Eigen test size) with both ablation sweeps.

Synthetic arrays of KITTI's sizes stand in for cached ground truth and
predictions (the real Eigen split is not on this machine): 375x1242 sparse
ground truth (~4% of pixels, like a HDL-64 scan), 192x640 predictions, road
masks on the prediction grid. Every method and all 17 ablation settings run,
the paper's protocol throughout; the first pass fills the per-frame cache,
the second resumes from it.

    python benchmarks/evaluate.py [--frames 697]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from roadscale.evaluation import EvalConfig, FrameInputs, evaluate_frames
from roadscale.geometry import rescale_intrinsics
from roadscale.synth import plane_scene

K_KITTI = np.array([[721.5377, 0.0, 609.5593], [0.0, 721.5377, 172.854], [0.0, 0.0, 1.0]])


def make_frames(n: int):
    rng = np.random.default_rng(0)
    K_pred = rescale_intrinsics(K_KITTI, (375, 1242), (192, 640))
    base = [
        (plane_scene((375, 1242), K_KITTI, pitch_deg=p, roll_deg=r, seed=i),
         plane_scene((192, 640), K_pred, pitch_deg=p, roll_deg=r, seed=i))
        for i, (p, r) in enumerate(rng.uniform(-1, 1, (8, 2)))
    ]  # fmt: skip
    sparsity = rng.random((375, 1242)) < 0.04

    def load(i: int) -> FrameInputs:
        gt_scene, pred_scene = base[i % len(base)]
        k = 20.0 + 10.0 * np.sin(i / 30.0)
        noise = np.random.default_rng(i).normal(1.0, 0.03, pred_scene.depth.shape)
        return FrameInputs(
            name=f"frame{i:04d}",
            sequence=f"seq{i // 100}",
            depth=pred_scene.depth * noise / k,
            K=K_pred,
            road_mask=pred_scene.road_mask,
            gt_depth=np.where(sparsity, gt_scene.depth, 0.0),
        )

    return [f"frame{i:04d}" for i in range(n)], load


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=697)
    args = parser.parse_args()
    names, load = make_frames(args.frames)
    inputs = [load(i) for i in range(len(names))]  # "cached": in memory before the clock starts
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        result = evaluate_frames(names, lambda i: inputs[i], EvalConfig(), cache_dir=cache)
        first = time.perf_counter() - t
        t = time.perf_counter()
        evaluate_frames(names, lambda i: inputs[i], EvalConfig(), cache_dir=cache)
        resumed = time.perf_counter() - t
    print(f"evaluate, {len(names)} frames, Table 1 + 9 distance + 8 lateral settings:")
    print("| run | seconds | ms per frame |")
    print("| --- | --- | --- |")
    print(f"| full evaluation (target < 60 s) | {first:.1f} | {1e3 * first / len(names):.1f} |")
    print(f"| rerun resuming from the per-frame cache | {resumed:.1f} | {1e3 * resumed / len(names):.1f} |")
    print(
        f"road method Abs Rel {result.rows['road'].errors.abs_rel:.4f}, "
        f"GT median {result.rows['gt_median'].errors.abs_rel:.4f}"
    )


if __name__ == "__main__":
    main()
