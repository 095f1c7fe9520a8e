"""The demo's video path: the synthetic drive as an MP4, through ``predict``'s library, to a
colourised metric-depth MP4 that the report shows.

``drive.mp4`` (the rendered frames, H.264) and ``drive.yaml`` (its camera file, read by
``predict`` as the video's own camera) go in ``data/``; the predict run folder is
``predict/`` (resumable like any run); the metric-depth video is ``depth_video.mp4``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..camera import Camera, write_camera_file
from ..io.run_folder import RunFolder
from ..io.video import write_mp4
from ..runs.inputs import InputFile, iter_frames
from ..runs.predict import PREDICT_OUTPUTS, PredictOptions, run_predict, write_video
from ..runs.stack import Stack

__all__ = ["demo_video", "VIDEO_FPS"]

VIDEO_FPS = 10.0


def demo_video(data, out: str | os.PathLike, depth_model, progress=None) -> dict[str, Path]:
    """Write the drive's MP4, predict it (ground detector, crop framing), write the depth MP4.

    Returns {"drive": the input MP4, "depth_video": the metric-depth MP4, "run": the run folder}.
    """
    out = Path(out)
    frames = data.frames
    calibration = frames.calibration(0)
    size = frames.image_size(0)
    camera = Camera.from_K(calibration.K_for(size), size, camera_height=data.camera_height, name="drive.yaml")
    drive, camera_file = out / "data" / "drive.mp4", out / "data" / "drive.yaml"
    renders = list((out / "data").glob("render_*.json"))  # a re-render makes the MP4 stale
    stale = not drive.is_file() or any(r.stat().st_mtime > drive.stat().st_mtime for r in renders)
    if stale:
        write_mp4(drive, (frames.image(i) for i in range(len(frames))), VIDEO_FPS, crf=18)
    write_camera_file(camera_file, camera, "the demo drive's camera (predict reads it beside drive.mp4)")
    run_path = out / "predict"
    options = PredictOptions(output_grid="network", panels=True)
    settings = {
        "depth_model": repr(depth_model),
        "road_source": data.road.identity,
        "framing": "crop",
        **options.settings(),
    }
    run = RunFolder(run_path, "predict", settings, PREDICT_OUTPUTS, overwrite=True, resume=False)
    items = iter_frames(
        [InputFile(drive, "video")], lambda path, shape: camera.for_image(shape), {drive: size}
    )
    stack = Stack.of(depth_model, data.road, "crop")
    with run:
        result = run_predict(
            items,
            run,
            stack.pipeline_for,
            options,
            progress=(lambda total: progress(total)) if progress else None,
            total=len(frames),
        )
        depth_video = out / "depth_video.mp4"
        write_video(run_path, result.rows, depth_video, VIDEO_FPS)
    return {"drive": drive, "depth_video": depth_video, "run": run_path}
