"""`roadscale calibrate`: one depth map (or the built-in example) -> scale, plane, pitch, roll."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from ..calibration import RoadCalibrator
from ..geometry import rescale_intrinsics
from ..io import depth_from_disparity, read_depth_file, read_mask_png, save_npy, write_json
from ..synth import plane_scene
from .common import UserError, check_height, console, parse_intrinsics, parse_size, reports_errors


def _print(cal, truth: dict | None = None) -> None:
    table = Table(title="roadscale calibration", show_edge=False)
    table.add_column("quantity")
    table.add_column("estimated", justify="right")
    if truth:
        table.add_column("true", justify="right")
    rows = [
        ("ok", str(cal.ok), None),
        ("reason", cal.reason or "-", None),
        ("scale (m per unit)", f"{cal.scale:.4f}", truth and f"{truth['scale']:.4f}"),
        ("pitch (deg)", f"{cal.pitch_deg:+.3f}", truth and f"{truth['pitch_deg']:+.3f}"),
        ("roll (deg)", f"{cal.roll_deg:+.3f}", truth and f"{truth['roll_deg']:+.3f}"),
        ("road points", str(cal.num_points), None),
        ("inlier ratio", f"{cal.inlier_ratio:.3f}", None),
    ]
    for name, est, true in rows:
        table.add_row(name, est, *([true or ""] if truth else []))
    console.print(table)


@reports_errors
def calibrate(
    depth_file: Path = typer.Argument(
        None, help="Depth or disparity map: .npy (H, W) or KITTI 16-bit PNG (metres x 256)."
    ),
    road_mask: Path = typer.Option(None, "--road-mask", help="Road mask PNG (non-zero = road)."),
    intrinsics: str = typer.Option(
        None, "--intrinsics", help="fx,fy,cx,cy in pixels of the image given by --intrinsics-size."
    ),
    intrinsics_size: str = typer.Option(
        None, "--intrinsics-size", help="HxW the intrinsics refer to (default: the map's size)."
    ),
    disparity: bool = typer.Option(
        False, "--disparity", help="The file holds disparity (1/depth), not depth."
    ),
    camera_height: float = typer.Option(1.65, help="Camera height above the road, metres."),
    max_distance: float = typer.Option(30.0, help="Flat-road window: max Z, metres."),
    max_lateral: float = typer.Option(3.0, help="Flat-road window: max |X|, metres."),
    method: str = typer.Option("lmeds", help="Plane fit: lmeds, ransac or lstsq."),
    output: Path = typer.Option(None, "--output", "-o", help="Write the metric depth (.npy)."),
    json_out: Path = typer.Option(None, "--json", help="Write the calibration as JSON."),
    example: bool = typer.Option(
        False, "--example", help="Calibrate a built-in synthetic road scene with a known answer."
    ),
    seed: int = typer.Option(0, help="Random seed of the plane fit (and of --example)."),
):
    """Calibrate one relative depth map on the road plane and print scale, pitch and roll."""
    check_height(camera_height)
    truth = None
    if example:
        rng = np.random.default_rng(seed)
        pitch, roll, scale = rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(10, 40)
        scene = plane_scene(camera_height=camera_height, pitch_deg=pitch, roll_deg=roll, seed=seed)
        noise = rng.normal(1.0, 0.02, scene.depth.shape)
        depth, mask, K = scene.depth * noise / scale, scene.road_mask, scene.K
        truth = {"scale": scale, "pitch_deg": pitch, "roll_deg": roll}
        console.print(
            "[bold]Example:[/] a synthetic 192x640 road with walls and cars, depth divided by an "
            "unknown scale, 2% depth noise."
        )
    else:
        if depth_file is None or road_mask is None or intrinsics is None:
            raise UserError(
                "give a depth file, --road-mask and --intrinsics (or --example for a built-in scene)"
            )
        values = read_depth_file(depth_file, "disparity" if disparity else "depth")
        depth = depth_from_disparity(values) if disparity else values
        mask = read_mask_png(road_mask)
        if mask.shape != depth.shape:
            raise UserError(f"{road_mask}: mask is {mask.shape}, the depth map is {depth.shape}")
        K = parse_intrinsics(intrinsics)
        if intrinsics_size:
            K = rescale_intrinsics(K, parse_size(intrinsics_size), depth.shape)
    calibrator = RoadCalibrator(
        camera_height=camera_height,
        max_distance=max_distance,
        max_lateral=max_lateral,
        method=method,
        seed=seed,
    )
    cal = calibrator.calibrate(depth, mask, K)
    _print(cal, truth)
    if json_out:
        write_json(json_out, {**cal.as_row(), **({"truth": truth} if truth else {})})
    if output:
        if not cal.ok:
            raise UserError(f"no metric depth written: the calibration failed ({cal.reason})")
        save_npy(output, cal.metric_depth(depth).astype(np.float32))
    if not cal.ok:
        raise typer.Exit(1)
