"""The whole predict chain per frame, beside the bare torch depth network, on the real KITTI frames.

On the 40 frames of drive 0060 in ../shared (1242x375 PNG files), in one process:

- the bare depth network: RT-MonoDepth-S on torch, the frames already resized in memory, in
  batches as the chain uses (the figure the chain is compared with);
- the chain: ``runs.predict.run_predict`` from the PNG files to every output file (crop framing,
  metric depth at the input's resolution, vis, road mask, the table), for each road model and
  backend, with the seconds of each stage (the reader, network, road and calibration stages
  overlap the writer's, so they add up to more than the wall time);
- start-up: a fresh process importing roadscale, loading and compiling the networks (warm caches);
- the leanest chain with a road network: adas at the depth network's 192x640 and the outputs on
  the network's grid (``--output-grid network``), OpenVINO.

    python benchmarks/chain.py [--frames 40]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared"
DRIVE = SHARED / "data" / "kitti_raw" / "2011_09_26" / "2011_09_26_drive_0060_sync"
RTMONO = SHARED / "models" / "rtmonodepth-s" / "mono_640x192"
ADAS = SHARED / "models" / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
ROADS = {
    "road-segmentation-adas (OpenVINO)": f"adas:{ADAS}",
    "ESPNetv2": f"espnetv2:{SHARED / 'models/espnetv2/espnetv2_s_2.0_city_1024x512.pth'}",
    "ground detector (no network)": "ground",
}  # fmt: skip
BATCH = 4

_STARTUP = """
import time
start = time.perf_counter()
from pathlib import Path
from roadscale.camera import read_camera_file
from roadscale.networks import load_depth_model
from roadscale.networks.backends import compile_depth_model
from roadscale.pipeline import MetricDepthPipeline
from roadscale.road_sources import road_source_from_spec
model = compile_depth_model(load_depth_model(Path({model!r})), {backend!r})
road = road_source_from_spec({road!r}, backend={road_backend!r})
camera = read_camera_file(Path({calib!r}))
MetricDepthPipeline(model, road, camera)
print(time.perf_counter() - start)
"""


def bare_network_ms(images: list[np.ndarray]) -> float:
    from roadscale.networks import load_depth_model
    from roadscale.networks.models import images_to_tensor

    model = load_depth_model(RTMONO)
    tensors = [
        images_to_tensor(np.stack(images[k : k + BATCH]), (192, 640)) for k in range(0, len(images), BATCH)
    ]
    model.predict_disparity(tensors[0])  # warm
    start = time.perf_counter()
    for tensor in tensors:
        model.predict_disparity(tensor)
    return 1e3 * (time.perf_counter() - start) / len(images)


def chain(
    paths: list[Path], road_spec: str, backend: str, output_grid: str = "input", road_every: int = 1,
    files: tuple[str, ...] | None = None, scales: list | None = None, refind: bool = False,
) -> tuple[float, dict]:  # fmt: skip
    """ms a frame of the whole chain and of each stage; ``scales`` (a list) gets each frame's scale."""
    from roadscale.camera import read_camera_file
    from roadscale.io.run_folder import RunFolder
    from roadscale.networks import load_depth_model
    from roadscale.networks.backends import compile_depth_model
    from roadscale.pipeline import MetricDepthPipeline, StageTimer
    from roadscale.road_sources import road_source_from_spec
    from roadscale.runs.inputs import InputFile, check_inputs, iter_frames
    from roadscale.runs.predict import PREDICT_OUTPUTS, PredictOptions, run_predict

    road_backend = "openvino" if backend != "torch" else "torch"
    model = compile_depth_model(load_depth_model(RTMONO), backend)
    road = road_source_from_spec(road_spec, backend=road_backend)
    camera = read_camera_file(DRIVE.parent / "calib_cam_to_cam.txt")
    timer = StageTimer(enabled=True)
    pipeline = MetricDepthPipeline(model, road, camera)
    pipeline.timer = timer
    inputs = [InputFile(p, "image") for p in paths]
    sizes = check_inputs(inputs)
    batch = max(BATCH, road_every)
    # A warm-up pass over one batch (first-call allocations), then the measured run.
    for attempt in ("warm", "measured"):
        out = Path(tempfile.mkdtemp(prefix="roadscale-chain-"))
        run = RunFolder(out, "predict", {}, PREDICT_OUTPUTS)
        chosen = inputs[:batch] if attempt == "warm" else inputs
        items = iter_frames(chosen, lambda path, size: camera, sizes)
        if attempt == "measured":
            timer.seconds.clear()
        start = time.perf_counter()
        with run:
            options = PredictOptions(
                output_grid=output_grid, batch_size=batch, road_every=road_every, refind=refind
            )
            if files is not None:
                options = replace(options, files=files)
            result = run_predict(items, run, lambda cam: pipeline, options, timer=timer)
        wall = time.perf_counter() - start
    if scales is not None:
        scales += [float(row["scale"]) for row in result.rows]
    n = len(inputs)
    return 1e3 * wall / n, {stage: 1e3 * s / n for stage, s in timer.seconds.items()}


def startup_s(road_spec: str, backend: str) -> tuple[float, float]:
    road_backend = "openvino" if backend != "torch" else "torch"
    code = _STARTUP.format(model=str(RTMONO), backend=backend, road=road_spec, road_backend=road_backend,
                           calib=str(DRIVE.parent / "calib_cam_to_cam.txt"))  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # fills the caches
    start = time.perf_counter()
    inner = float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                 text=True).stdout.strip())  # fmt: skip
    return time.perf_counter() - start, inner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--road-every-only", action="store_true", help="only the --road-every rows")
    args = parser.parse_args()
    from roadscale.io import read_rgb

    paths = sorted((DRIVE / "image_02" / "data").glob("*.png"))[: args.frames]
    if not paths:
        sys.exit(f"no frames under {DRIVE}")
    images = [read_rgb(p) for p in paths]
    bare = bare_network_ms(images)
    print(f"{len(paths)} real KITTI frames (1242x375 PNG), batches of {BATCH}, this machine's CPU")
    print(f"bare torch RT-MonoDepth-S 640x192, frames resized in memory: {bare:.1f} ms a frame\n")
    if args.road_every_only:
        road_every_rows(paths, bare)
        return
    print(
        "| road model | backend | chain ms / frame | frames/s | / bare torch network | stages, ms / frame "
        "(overlapping) | start-up s (process / after import) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, spec in ROADS.items():
        for backend in ("openvino", "onnx", "torch"):
            if backend == "onnx" and not name.startswith("road-seg"):
                continue
            per_frame, stages = chain(paths, spec, backend)
            whole, inner = startup_s(spec, backend)
            stage_text = ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
            print(
                f"| {name} | {backend} | {per_frame:.1f} | {1e3 / per_frame:.1f} | {per_frame / bare:.2f}x | "
                f"{stage_text} | {whole:.1f} / {inner:.1f} |"
            )
    lean = f"adas:{ADAS}@192x640"
    per_frame, stages = chain(paths, lean, "openvino", output_grid="network")
    whole, inner = startup_s(lean, "openvino")
    stage_text = ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
    print(
        f"| road-segmentation-adas @ 192x640, --output-grid network | openvino | {per_frame:.1f} | "
        f"{1e3 / per_frame:.1f} | {per_frame / bare:.2f}x | {stage_text} | {whole:.1f} / {inner:.1f} |"
    )
    print()
    road_every_rows(paths, bare)


def road_every_rows(paths: list[Path], bare: float) -> None:
    """``--road-every N`` and ``auto`` (adas: 4, and a stale held road found again): adas on OpenVINO,
    the depth files only (no per-frame pictures); the scale against every-frame segmentation's
    (N = 1) on the same frames. Then the same on a cut: drive 0060's first 18 frames followed by
    drive 0023's 7 in one sequence (the cut falls inside a batch of 4)."""
    cut = sorted((DRIVE / "image_02" / "data").glob("*.png"))[:18]
    cut += sorted((DRIVE.parent / "2011_09_26_drive_0023_sync" / "image_02" / "data").glob("*.png"))
    with tempfile.TemporaryDirectory() as tmp:
        sequence = []
        for k, path in enumerate(cut):  # one folder: one sequence
            sequence.append(Path(tmp) / f"{k:03d}.png")
            sequence[-1].symlink_to(path)
        for title, frames in (
            (f"drive 0060, {len(paths)} frames", paths),
            ("a cut: 0060 then 0023", sequence),
        ):
            print(f"\n{title}\n")
            header = "| --road-every | chain ms / frame | frames/s | / bare torch network | road ms / frame |"
            print(header + " scale vs every frame: median, worst |")
            print("| --- | --- | --- | --- | --- | --- |")
            reference: list[float] = []
            for every, refind in ((1, False), (2, False), (4, False), (8, False), (4, True)):
                scales: list[float] = []
                per_frame, stages = chain(frames, f"adas:{ADAS}", "openvino", road_every=every,
                                          files=("depth",), scales=scales, refind=refind)  # fmt: skip
                reference = reference or scales
                change = np.abs(np.array(scales) / np.array(reference) - 1) * 100
                cells = f"{stages.get('road', 0.0):.1f} | {np.median(change):.2f}%, {change.max():.2f}%"
                name = "auto (4, found again)" if refind else str(every)
                speed = f"{per_frame:.1f} | {1e3 / per_frame:.1f} | {per_frame / bare:.2f}x"
                print(f"| {name} | {speed} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
