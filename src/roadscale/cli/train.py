"""`roadscale train`: the Monodepth2 self-supervised recipe (one process, or under torchrun)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import typer

from ..io.paths import check_output_folder
from .common import console, reports_errors

# torch imported where used: the command line starts, and the numpy core runs, without loading it.


@reports_errors
def train(
    config: Path = typer.Option(None, help="JSON file of TrainConfig fields; flags below override it."),
    data_path: Path = typer.Option(None, help="KITTI raw layout root (real KITTI or `roadscale synth`)."),
    split: Path = typer.Option(None, help="Training split file (Eigen-Zhou format)."),
    val_split: Path = typer.Option(None, help="Held-out split: GT-median Abs Rel after every epoch."),
    out: Path = typer.Option(None, "--out", "-o", help="Run folder: models/, log.csv, config.json."),
    arch: str = typer.Option(None, help="rtmonodepth-s (default), resnet18 or resnet50, from scratch."),
    height: int = typer.Option(None, help="Training height (multiple of 32; default 192)."),
    width: int = typer.Option(None, help="Training width (multiple of 32; default 640)."),
    batch_size: int = typer.Option(None, help="Samples per step (per process; default 12)."),
    num_epochs: int = typer.Option(None, help="Epochs (default 20)."),
    learning_rate: float = typer.Option(None, help="Adam learning rate (default 1e-4)."),
    scheduler_step_size: int = typer.Option(None, help="Epochs between x0.1 decays (default 15)."),
    disparity_smoothness: float = typer.Option(None, help="Smoothness weight (default 1e-3)."),
    max_steps: int = typer.Option(None, help="Stop after this many steps."),
    max_minutes: float = typer.Option(None, help="Stop, and save, after this many minutes."),
    num_workers: int = typer.Option(None, help="Data loader worker processes (default 0)."),
    seed: int = typer.Option(None, help="Seed of the initialisation, shuffling and augmentation."),
    device: str = typer.Option(None, help="auto, cpu or cuda."),
    framing: str = typer.Option(
        None,
        help="squash (default: each image resized whole) or crop (the window `predict --framing crop` "
        "shows the network; a drive's camera.yaml, else its calibration, places it).",
    ),
    init_depth: Path = typer.Option(
        None, help="Start the depth network from this checkpoint folder (encoder.pth, depth.pth): fine-tune."
    ),
    resume: bool = typer.Option(
        False, help="Continue from out/models/latest.json (step count, LR, Adam state)."
    ),
):
    """Train a depth network with the Monodepth2 monocular recipe; checkpoints load like official ones."""
    from ..training import TrainConfig, Trainer

    if out is not None:
        check_output_folder(out, "--out", inputs=[data_path, split, val_split, init_depth, config])

    overrides = {
        "data_path": str(data_path) if data_path else None, "split": str(split) if split else None,
        "val_split": str(val_split) if val_split else None, "out": str(out) if out else None, "arch": arch,
        "height": height, "width": width, "batch_size": batch_size, "num_epochs": num_epochs,
        "learning_rate": learning_rate, "scheduler_step_size": scheduler_step_size,
        "disparity_smoothness": disparity_smoothness, "max_steps": max_steps, "max_minutes": max_minutes,
        "num_workers": num_workers, "seed": seed, "device": device, "framing": framing,
        "init_depth": str(init_depth) if init_depth else None,
    }  # fmt: skip
    if config is not None:
        cfg = TrainConfig.from_json(config, **overrides)
    else:
        cfg = dataclasses.replace(TrainConfig(), **{k: v for k, v in overrides.items() if v is not None})
    trainer = Trainer(cfg, resume=resume)
    if trainer.rank == 0:
        console.print(
            f"training {cfg.arch} at {cfg.height}x{cfg.width} ({cfg.framing}"
            f"{', from ' + cfg.init_depth if cfg.init_depth else ''}) on {len(trainer.dataset)} samples "
            f"({trainer.dataset.dropped} lines without neighbours), {trainer.world_size} process(es)"
        )
    last = trainer.train()
    checksum_file = Path(cfg.out) / f"checksum_rank{trainer.rank}.json"
    checksum_file.write_text(
        json.dumps({"rank": trainer.rank, "checksum": trainer.parameter_checksum(), "step": trainer.step})
    )
    if trainer.rank == 0:
        console.print(
            f"done: step {last.get('step')}, loss {last.get('loss')}, val Abs Rel {last.get('val_abs_rel')}"
        )
