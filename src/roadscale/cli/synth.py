"""`roadscale synth`: render synthetic driving sequences in the KITTI raw layout."""

from __future__ import annotations

from pathlib import Path

import typer
from tqdm import tqdm

from ..camera import read_camera_file
from ..io.paths import check_output_folder
from ..io.run_folder import lock_folder
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..synth import write_sequence
from .common import UserError, check_height, check_range, console, parse_size, reports_errors


@reports_errors
def synth(
    out: Path = typer.Option(..., "--out", "-o", help="Root folder (KITTI raw layout is written inside)."),
    seeds: str = typer.Option("0", help="World seeds, one sequence each: '3' or '0,1,2' or '0-4'."),
    frames: int = typer.Option(100, help="Frames per sequence."),
    size: str = typer.Option("192x640", help="Image size HxW."),
    speed: float = typer.Option(1.0, help="Metres per frame."),
    camera_height: float = typer.Option(NOMINAL_CAMERA_HEIGHT, help="Nominal camera height, metres."),
    workers: int = typer.Option(0, help="Rendering processes (0: every core)."),
    truck: str = typer.Option(
        None, help="START-END: frames START to END-1 have a truck 4 m ahead in the lane, hiding the road."
    ),
    camera: Path = typer.Option(
        None,
        help="Render this pinhole camera (a camera file: size, K, camera height 1.1-2.2 m, mounting "
        "pitch and roll up to +-5 deg) instead of --size and --camera-height.",
    ),
):
    """Synthetic drives with exact depth, labels, poses, camera height, pitch, roll and sparse LiDAR."""
    check_height(camera_height)
    shape = parse_size(size)
    check_range("--frames", frames, 1, 1_000_000)
    check_range("--speed", speed, 0, 100, low_open=True)
    check_range("--workers", workers, 0, 1024)
    seed_list = parse_seeds(seeds)
    truck_frames = None
    if truck is not None:
        bounds = truck.split("-")
        if (
            len(bounds) != 2
            or not all(b.isascii() and b.isdigit() for b in bounds)
            or int(bounds[0]) >= int(bounds[1])
        ):
            raise UserError(f"--truck must be START-END with START < END (frames), got {truck!r}")
        truck_frames = (int(bounds[0]), int(bounds[1]))
    cam = None
    if camera is not None:
        cam = read_camera_file(camera)
        if not 1.1 <= cam.camera_height <= 2.2 or abs(cam.pitch_deg) > 5 or abs(cam.roll_deg) > 5:
            raise UserError(
                f"--camera {camera}: the synthetic world renders camera heights 1.1-2.2 m and mounting "
                f"pitch/roll up to 5 deg (got {cam.camera_height:g} m, {cam.pitch_deg:g}, "
                f"{cam.roll_deg:g} deg)"
            )
        if cam.width * cam.height > 8_000_000:
            raise UserError(f"--camera {camera}: at most 8 Mpixel a frame (got {cam.width}x{cam.height})")
    check_output_folder(out, "--out", inputs=[camera])
    with lock_folder(out, "--out"):
        for seed in seed_list:
            bar = lambda it, n, s=seed: tqdm(it, total=n, desc=f"synth seed {s}", unit="frame")  # noqa: E731
            write_sequence(
                out,
                seed,
                frames,
                shape,
                speed,
                camera_height,
                workers or None,
                progress=bar,
                truck_frames=truck_frames,
                camera=cam,
            )
            console.print(f"seed {seed}: {frames} frames -> {out}/splits/synth_{seed:04d}.txt", markup=False)


MAX_SEED = 2**32 - 1
MAX_SEEDS = 10_000


def parse_seeds(text: str) -> list[int]:
    """'3', '0,1,2' or '0-4' (inclusive) -> seeds; empty, reversed, negative or huge lists are refused."""
    usage = f"--seeds must be seeds 0..{MAX_SEED} like '3', '0,1,2' or '0-4', got {text!r}"
    parts = [p.strip() for p in text.split(",")]
    seeds: list[int] = []
    for part in parts:
        bounds = part.split("-")
        if len(bounds) not in (1, 2) or not all(b.isascii() and b.isdigit() for b in bounds):
            raise UserError(usage)
        lo, hi = int(bounds[0]), int(bounds[-1])
        if hi > MAX_SEED:
            raise UserError(usage)
        if hi < lo:
            raise UserError(f"--seeds {part!r}: the range is reversed; write it low-high such as '{hi}-{lo}'")
        if hi - lo + 1 + len(seeds) > MAX_SEEDS:
            raise UserError(f"--seeds {text!r}: more than {MAX_SEEDS} sequences")
        seeds += range(lo, hi + 1)
    if len(set(seeds)) != len(seeds):
        raise UserError(f"--seeds {text!r}: a seed is given twice")
    return seeds
