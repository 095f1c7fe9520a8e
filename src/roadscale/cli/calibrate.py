"""`roadscale calibrate`: one depth map (or the built-in example) -> scale, plane, pitch, roll."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from ..calibration import CalibrationKind, RoadCalibrator
from ..calibration.result import resolve_calibration
from ..calibration.road import FIT_METHODS
from ..geometry import rescale_intrinsics
from ..io import depth_from_disparity, read_depth_file, read_mask_png, save_npy, write_json
from ..io.paths import check_output_file
from ..nominal import NOMINAL_CAMERA_HEIGHT, ROAD_MAX_DISTANCE, ROAD_MAX_LATERAL
from ..synth import plane_scene
from ..validation import check_choice
from .common import (
    EXIT_NO_SCALE,
    UserError,
    calibration_option,
    check_calibration,
    check_height,
    check_range,
    console,
    error_line,
    parse_intrinsics,
    parse_size,
    reports_errors,
)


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
        ("calibration", str(cal.kind), None),
        ("shift (1/m)", f"{cal.shift:+.5f}", truth and "0"),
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
    camera_height: float = typer.Option(NOMINAL_CAMERA_HEIGHT, help="Camera height above the road, metres."),
    max_distance: float = typer.Option(ROAD_MAX_DISTANCE, help="Flat-road window: max Z, metres."),
    max_lateral: float = typer.Option(ROAD_MAX_LATERAL, help="Flat-road window: max |X|, metres."),
    method: str = typer.Option("lmeds", help="Plane fit: lmeds, ransac or lstsq."),
    calibration: str = calibration_option(CalibrationKind.SCALE.value),
    output: Path = typer.Option(None, "--output", "-o", help="Write the metric depth (.npy)."),
    json_out: Path = typer.Option(None, "--json", help="Write the calibration as JSON."),
    example: bool = typer.Option(
        False, "--example", help="Calibrate a built-in synthetic road scene with a known answer."
    ),
    seed: int = typer.Option(0, help="Random seed of the plane fit (and of --example)."),
):
    """Calibrate one relative depth map on the road plane and print scale, pitch and roll.

    Exit code 0 when calibrated, 1 when the frame got no scale (nothing is written then), 2 on bad input.
    """
    # Every option and output is checked before anything is read or written.
    check_height(camera_height)
    check_range("--max-distance", max_distance, 0, 1000, low_open=True)
    check_range("--max-lateral", max_lateral, 0, 1000, low_open=True)
    check_choice("--method", method, FIT_METHODS)
    check_calibration(calibration)
    check_range("--seed", seed, 0, 2**63 - 1)
    inputs = [p for p in (depth_file, road_mask) if p is not None]
    if output is not None:
        check_output_file(output, "--output", inputs, suffixes=(".npy",))
    if json_out is not None:
        check_output_file(json_out, "--json", inputs, suffixes=(".json",))
        if output is not None and same_file_name(output, json_out):
            raise UserError("--output and --json name the same file")
    if example:
        if depth_file is not None or road_mask is not None or intrinsics is not None:
            raise UserError(
                "--example calibrates a built-in scene: give no depth file, --road-mask or --intrinsics"
            )
        depth, mask, K, truth = _example_frame(camera_height, seed)
    else:
        if depth_file is None or road_mask is None or intrinsics is None:
            raise UserError(
                "give a depth file, --road-mask and --intrinsics (or --example for a built-in scene)"
            )
        depth, mask, K = _read_frame(depth_file, road_mask, intrinsics, intrinsics_size, disparity)
        truth = None
    calibrator = RoadCalibrator(
        camera_height=camera_height,
        max_distance=max_distance,
        max_lateral=max_lateral,
        method=method,
        seed=seed,
        kind=resolve_calibration(calibration, depth.shape[1]),
    )
    cal = calibrator.calibrate(depth, mask, K)
    _print(cal, truth)
    if not cal.ok:
        error_line(f"no scale for this frame ({cal.reason}); nothing written")
        raise typer.Exit(EXIT_NO_SCALE)
    # Only now, after success: the metric depth first, so that a failure there leaves no JSON behind.
    if output:
        save_npy(output, cal.metric_depth(depth).astype(np.float32))
    if json_out:
        write_json(json_out, {**cal.as_row(), **({"truth": truth} if truth else {})})


def _example_frame(camera_height: float, seed: int):
    """A built-in synthetic road frame: (depth, road mask, K, the true scale, pitch and roll)."""
    rng = np.random.default_rng(seed)
    pitch, roll, scale = rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(10, 40)
    scene = plane_scene(camera_height=camera_height, pitch_deg=pitch, roll_deg=roll, seed=seed)
    noise = rng.normal(1.0, 0.02, scene.depth.shape)
    console.print(
        "Example: a synthetic 192x640 road with walls and cars, depth divided by an "
        "unknown scale, 2% depth noise.",
        markup=False,
    )
    return (
        scene.depth * noise / scale,
        scene.road_mask,
        scene.K,
        {"scale": scale, "pitch_deg": pitch, "roll_deg": roll},
    )


def _read_frame(
    depth_file: Path, road_mask: Path, intrinsics: str, intrinsics_size: str | None, disparity: bool
):
    """(depth, road mask, K for the map's size) from the files and options given."""
    K = parse_intrinsics(intrinsics)
    K_size = parse_size(intrinsics_size, "--intrinsics-size") if intrinsics_size else None
    values = read_depth_file(depth_file, "disparity" if disparity else "depth")
    depth = depth_from_disparity(values) if disparity else values
    mask = read_mask_png(road_mask)
    if mask.shape != depth.shape:
        raise UserError(f"{road_mask}: mask is {mask.shape}, the depth map is {depth.shape}")
    if K_size is not None:
        K = rescale_intrinsics(K, K_size, depth.shape)
    return depth, mask, K


def same_file_name(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()
