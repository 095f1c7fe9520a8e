"""Beyond one machine: two short videos over a local Ray with two workers give the single run's rows."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import SHARED

from roadscale.camera import Camera, write_camera_file
from roadscale.io.video import write_mp4
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld

pytest.importorskip("ray", reason="Ray is installed by the test extra (pip install -e '.[test]')")

CAMERA = Camera(300.0, 300.0, 239.5, 134.5, 480, 270, camera_height=1.5)


def _run(*args, timeout=600):
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    command = [sys.executable, "-m", "roadscale", "predict", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)


def test_two_videos_on_two_ray_workers_give_the_single_process_rows(tmp_path):
    videos = []
    for k in range(2):
        world = SynthWorld(seed=310 + k, camera_height=CAMERA.camera_height)
        frames = [world.render(i, CAMERA.size, CAMERA.K, lidar=False).rgb for i in range(6)]
        video = tmp_path / f"drive{k}.mp4"
        write_mp4(video, frames, fps=10.0, crf=12)
        write_camera_file(video.with_suffix(".yaml"), CAMERA)
        videos.append(video)
    common = ["--depth-model", shipped_model_folder(), "--temporal", "offline", "--batch-size", "2"]
    single = _run(*videos, *common, "-o", tmp_path / "single")
    assert single.returncode == 0, single.stderr
    # A folder holding another run: --ray obeys a plain run's rules (its tables are not rewritten).
    tables = (tmp_path / "single" / "calibration.csv").read_bytes()
    refused = _run(*videos, *common, "-o", tmp_path / "single", "--ray", "local", "--camera-height", "3.3")
    assert refused.returncode == 2 and "--overwrite" in refused.stderr, refused.stderr
    assert (tmp_path / "single" / "calibration.csv").read_bytes() == tables
    assert not (tmp_path / "single" / "inputs").exists()
    distributed = _run(*videos, *common, "-o", tmp_path / "ray", "--ray", "local", "--ray-workers", "2")
    assert distributed.returncode == 0, distributed.stderr
    merged = (tmp_path / "ray" / "calibration.csv").read_text()
    assert merged == (tmp_path / "single" / "calibration.csv").read_text()
    assert len(merged.splitlines()) == 13
    for k in range(2):  # each input is a run folder of its own: manifest, log, files
        folder = tmp_path / "ray" / "inputs" / f"drive{k}"
        log = (folder / "frames.jsonl").read_text().splitlines()
        assert len(log) == 6 and json.loads((folder / "manifest.json").read_text())["command"] == "predict"
    # Resumable per input: a rerun reuses every frame.
    again = _run(*videos, *common, "-o", tmp_path / "ray", "--ray", "local", "--ray-workers", "2", "--resume")
    assert again.returncode == 0, again.stderr
    assert "12 reused from the earlier run" in again.stdout
    assert (tmp_path / "ray" / "calibration.csv").read_text() == merged


@pytest.mark.skipif(not (SHARED / "data").is_dir(), reason="needs the real KITTI frames in ../shared")
def test_evaluate_over_ray_gives_the_single_process_tables(tmp_path):
    split = tmp_path / "split.txt"
    split.write_text("".join(f"2011_09_26/2011_09_26_drive_0023_sync {i:010d} l\n" for i in range(7)))
    model = SHARED / "models" / "rtmonodepth-s" / "mono_640x192"
    root = SHARED / "data" / "kitti_raw"
    args = ["evaluate", "--split", split, "--kitti-root", root, "--depth-model", model]
    args += ["--road-source", "ground", "--no-ablations"]
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}

    def run(*extra):
        command = [sys.executable, "-m", "roadscale", *map(str, args), *map(str, extra)]
        return subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)

    single = run("-o", tmp_path / "single")
    assert single.returncode == 0, single.stderr
    distributed = run("-o", tmp_path / "ray", "--ray", "local", "--ray-workers", "2")
    assert distributed.returncode == 0, distributed.stderr
    assert "ray: 7 frames in" in distributed.stdout
    tables = [json.loads((tmp_path / d / "results.json").read_text())["table1"] for d in ("single", "ray")]
    assert tables[0] == tables[1]
    assert len(list((tmp_path / "ray" / "cache").glob("*.npz"))) == 7
