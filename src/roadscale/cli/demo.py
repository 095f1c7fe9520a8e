"""`roadscale demo`: the first thing to run; no data, no downloads."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from tqdm import tqdm

from ..demo import DEFAULT_SEED, kitti_data, run_demo, synthetic_data
from ..io.paths import check_output_folder
from ..io.run_folder import lock_folder
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..road_spec import parse_road_spec
from .common import UserError, console, parse_size, print_metrics_table, reports_errors
from .options import CameraHeight, Workers, in_range

# torch imported where used: the command line starts, and the numpy core runs, without loading it.


def _progress(iterable, desc: str, total: int | None = None):
    return tqdm(iterable, desc=desc, total=total, unit="frame", dynamic_ncols=True, leave=False)


Frames = Annotated[
    int,
    typer.Option(
        help="Frames: synthetic frames to render (default 100), or the first KITTI frames (default all)."
    ),
    in_range(1, 100000),
]
WorldSeed = Annotated[
    int,
    typer.Option(help="Synthetic world seed (default 300, held out from training)."),
    in_range(0, 2**31 - 1),
]


def _render(out: Path, seed: int, n: int, shape: tuple[int, int], camera_height: float, workers: int):
    """The synthetic drive the demo runs on, rendered into ``out/data``."""
    console.print(f"rendering synthetic drive {seed}: {n} frames of {shape[0]}x{shape[1]} -> {out / 'data'}")
    progress = lambda it, total: _progress(it, "render", total)  # noqa: E731
    return synthetic_data(out / "data", seed, n, shape, camera_height, workers or None, progress=progress)


def print_demo_table(rows: dict) -> None:
    print_metrics_table(rows, "Table 1 on the demo's frames", bold="road", with_paper=False)


@reports_errors
def demo(
    out: Path = typer.Option(Path("roadscale-demo"), "--out", "-o", help="Report folder (a rerun resumes)."),
    frames: Frames = None,
    seed: WorldSeed = None,
    size: str = typer.Option("192x640", help="Synthetic image size HxW."),
    kitti_root: Path = typer.Option(
        None, help="Run on real KITTI raw frames instead (LiDAR = ground truth)."
    ),
    split: Path = typer.Option(None, help="With --kitti-root: split file (default every frame with a scan)."),
    road_model: str = typer.Option(
        None, help="With --kitti-root: road network KIND:PATH[@HxW] (default: the ground detector)."
    ),
    depth_model: Path = typer.Option(
        None, help="A Monodepth2-style checkpoint folder instead of the shipped one."
    ),
    camera_height: CameraHeight = NOMINAL_CAMERA_HEIGHT,
    workers: Workers = 0,
):
    """Render a held-out synthetic drive, predict, calibrate on the road, evaluate; write a report."""
    if kitti_root is None and (split is not None or road_model is not None):
        raise UserError("--split and --road-model need --kitti-root (the synthetic demo uses neither)")
    if kitti_root is not None and seed is not None:
        raise UserError("--seed is for the synthetic world; it has no meaning with --kitti-root")
    shape = parse_size(size)
    check_output_folder(out, "--out", inputs=[kitti_root, depth_model, split])
    if kitti_root is not None and not kitti_root.is_dir():
        raise UserError(f"--kitti-root {kitti_root}: KITTI raw root folder not found")
    if road_model is not None:
        parse_road_spec(road_model, "--road-model", allow=())
    if depth_model is not None and not depth_model.is_dir():
        raise UserError(f"--depth-model {depth_model}: no such checkpoint folder")
    started = time.perf_counter()
    seconds = {}
    model = model_name = None
    if depth_model is not None:  # before any rendering: a wrong path fails at once
        from ..networks import load_depth_model

        model, model_name = load_depth_model(depth_model), str(depth_model)
    with lock_folder(out, "--out"):
        if kitti_root is None:
            data = _render(
                out, DEFAULT_SEED if seed is None else seed, frames or 100, shape, camera_height, workers
            )
            seconds["render"] = time.perf_counter() - started
        else:
            data = kitti_data(kitti_root, split, road_model, camera_height, frames)
        result = run_demo(
            data,
            out,
            model,
            model_name or "",
            progress=_progress,
            seconds=seconds,
            log=lambda text: console.print(text, highlight=False),
        )
    print_demo_table(result.rows)
    console.print(
        f"report: {result.paths['html']} (self-contained) and {result.paths['markdown']}; "
        f"per-frame: {result.paths['csv']}; {time.perf_counter() - started:.0f} s in all",
        highlight=False,
    )
    console.print(f"open it: {result.paths['html'].resolve().as_uri()}", highlight=False, soft_wrap=True)
