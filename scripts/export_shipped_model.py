"""Turn a training checkpoint into the model shipped in ``roadscale/pretrained/`` (float16 + model card).

    python scripts/export_shipped_model.py --run runs/synth_rtmonodepth_s_64x192 \
        --command "roadscale train --config configs/synth_rtmonodepth_s_64x192.json" ...

Reads the run's latest checkpoint, ``config.json`` and ``log.csv``; writes
``encoder.pth`` and ``depth.pth`` in float16 and ``model.json`` (commands,
config, steps, training minutes, validation curve, the float16-vs-float32
difference of the predicted depth on the validation frames, SHA-256 of the files).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
from pathlib import Path

import numpy as np

from roadscale.io import write_json
from roadscale.kitti import KittiFrames, read_split_file
from roadscale.networks import load_depth_model
from roadscale.networks.checkpoint import save_depth_model
from roadscale.pretrained import SHIPPED_MODEL


def training_minutes(log: Path, last_step: int) -> tuple[float, list[float]]:
    """Minutes up to ``last_step`` over every invocation (``seconds`` restarts at each resume), val curve."""
    total, segment_end, previous, val = 0.0, 0.0, -1.0, []
    with open(log) as f:
        for row in csv.DictReader(f):
            if int(row["step"]) > last_step:
                break
            seconds = float(row["seconds"])
            if seconds < previous:  # a resumed invocation started
                total += segment_end
            segment_end = previous = seconds
            if row["val_abs_rel"]:
                val.append(round(float(row["val_abs_rel"]), 4))
    return (total + segment_end) / 60.0, val


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--run", type=Path, required=True, help="the training run folder")
    parser.add_argument("--epoch", type=int, help="the checkpoint weights_<epoch> (default: the latest)")
    parser.add_argument("--command", action="append", default=[], help="a command that made it (repeat)")
    parser.add_argument("--out", type=Path, default=Path("src/roadscale/pretrained") / SHIPPED_MODEL)
    parser.add_argument("--check-frames", type=int, default=20, help="validation frames for the fp16 check")
    args = parser.parse_args()

    latest = json.loads((args.run / "models" / "latest.json").read_text())
    checkpoint = args.run / "models" / (f"weights_{args.epoch}" if args.epoch else latest["folder"])
    state = json.loads((checkpoint / "trainer_state.json").read_text())
    config = json.loads((args.run / "config.json").read_text())
    model = load_depth_model(checkpoint)
    save_depth_model(args.out, model, half=True)
    shipped = load_depth_model(args.out)

    frames = KittiFrames(read_split_file(config["val_split"]), raw_root=config["data_path"])
    worst = 0.0
    for i in range(min(args.check_frames, len(frames))):
        a = model.predict_depth(frames.image(i))[0]
        b = shipped.predict_depth(frames.image(i))[0]
        worst = max(worst, float(np.max(np.abs(b - a) / a)))
    minutes, val = training_minutes(args.run / "log.csv", state["step"])
    card = {
        "name": SHIPPED_MODEL,
        "architecture": model.arch,
        "height": model.height,
        "width": model.width,
        "storage": "float16",
        "trained_from": "scratch (no pretrained weights)",
        "data": "roadscale synth --out synth-data --seeds 100-107 --frames 200 (train), "
        "--seeds 200 --frames 100 (validation), --seeds 300 --frames 100 (held-out test)",
        "commands": args.command,
        "config": config,
        "epoch": state["epoch"],
        "step": state["step"],
        "training_minutes": round(minutes, 1),
        "validation_gt_median_abs_rel_per_epoch": val,
        "fp16_max_relative_depth_difference": worst,
        "sha256": {
            name: hashlib.sha256((args.out / name).read_bytes()).hexdigest()
            for name in ("encoder.pth", "depth.pth")
        },
    }
    write_json(args.out / "model.json", card)
    sizes = {n: (args.out / n).stat().st_size for n in ("encoder.pth", "depth.pth")}
    print(
        json.dumps(
            {
                "out": str(args.out),
                "sizes": sizes,
                "fp16_max_rel_diff": worst,
                "minutes": card["training_minutes"],
                "step": state["step"],
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
