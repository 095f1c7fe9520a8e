"""Lean outputs: a run writes only the per-frame files asked for (``--outputs``), same numbers."""

from __future__ import annotations

import numpy as np
from helpers import run_predict
from PIL import Image

from roadscale.camera import Camera, write_camera_file
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld


def test_outputs_writes_only_the_files_asked_for_with_the_same_numbers(tmp_path):
    camera = Camera(200.0, 200.0, 159.5, 47.5, 320, 96, camera_height=1.6)
    world = SynthWorld(seed=324, camera_height=1.6)
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(3):
        Image.fromarray(world.render(k, camera.size, camera.K, lidar=False).rgb).save(frames / f"{k}.png")
    write_camera_file(frames / "camera.yaml", camera)
    model = ["--depth-model", shipped_model_folder()]
    assert run_predict(frames, *model, "-o", tmp_path / "all").returncode == 0
    lean = run_predict(frames, *model, "-o", tmp_path / "lean", "--outputs", "depth")
    assert lean.returncode == 0, lean.stderr
    written = {
        p.relative_to(tmp_path / "lean").as_posix() for p in (tmp_path / "lean").rglob("*") if p.is_file()
    }
    assert written == {"calibration.csv", "calibration.json", "manifest.json", "frames.jsonl",
                       "depth/0.npy", "depth/1.npy", "depth/2.npy"}  # fmt: skip
    for k in range(3):  # the same metres as the run that wrote every file
        np.testing.assert_array_equal(np.load(tmp_path / "lean" / "depth" / f"{k}.npy"),
                                      np.load(tmp_path / "all" / "depth" / f"{k}.npy"))  # fmt: skip
    assert (tmp_path / "lean" / "calibration.csv").read_text() == (
        tmp_path / "all" / "calibration.csv"
    ).read_text()
    # Only the tables and the video: no per-frame picture at all.
    movie = tmp_path / "depth.mp4"
    video = run_predict(frames, *model, "-o", tmp_path / "video", "--outputs", "none", "--video-out", movie)
    assert video.returncode == 0, video.stderr
    assert movie.stat().st_size > 0
    assert not any((tmp_path / "video" / sub).exists() for sub in ("depth", "vis", "road"))
    # A run resumed with other outputs is another run: refused, one line naming it.
    again = run_predict(frames, *model, "-o", tmp_path / "lean", "--resume")
    assert again.returncode == 2 and "files" in again.stderr and len(again.stderr.strip().splitlines()) == 1
