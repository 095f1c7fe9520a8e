"""`roadscale synth`: render synthetic driving sequences in the KITTI raw layout."""

from __future__ import annotations

from pathlib import Path

import typer
from tqdm import tqdm

from ..synth import write_sequence
from .common import UserError, check_height, console, parse_size, reports_errors


@reports_errors
def synth(
    out: Path = typer.Option(..., "--out", "-o", help="Root folder (KITTI raw layout is written inside)."),
    seeds: str = typer.Option("0", help="World seeds, one sequence each: '3' or '0,1,2' or '0-4'."),
    frames: int = typer.Option(100, help="Frames per sequence."),
    size: str = typer.Option("192x640", help="Image size HxW."),
    speed: float = typer.Option(1.0, help="Metres per frame."),
    camera_height: float = typer.Option(1.65, help="Nominal camera height, metres."),
    workers: int = typer.Option(0, help="Rendering processes (0: every core)."),
):
    """Synthetic drives with exact depth, labels, poses, camera height, pitch, roll and sparse LiDAR."""
    check_height(camera_height)
    shape = parse_size(size)
    if "-" in seeds:
        lo, hi = seeds.split("-", 1)
        seed_list = list(range(int(lo), int(hi) + 1))
    else:
        try:
            seed_list = [int(s) for s in seeds.split(",")]
        except ValueError:
            raise UserError(f"--seeds must be numbers like '0,1,2' or '0-4', got {seeds!r}") from None
    for seed in seed_list:
        bar = lambda it, n, s=seed: tqdm(it, total=n, desc=f"synth seed {s}", unit="frame")  # noqa: E731
        write_sequence(out, seed, frames, shape, speed, camera_height, workers or None, progress=bar)
        console.print(f"seed {seed}: {frames} frames -> {out}/splits/synth_{seed:04d}.txt")
