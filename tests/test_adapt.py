"""`roadscale adapt`: the user's drives teach the network, as real processes on real frames.

Real KITTI frames from ../shared (drive 0023: the car moving 0.9 m a frame) with RT-MonoDepth-S,
and a synthetic drive as an MP4 with the shipped network; budgets of a few steps.
"""

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import KITTI_RAW, MODELS, requires_shared
from helpers import assert_one_line_refusal
from PIL import Image

from roadscale.adapt import MIN_MOTION, still_difference
from roadscale.cli import main
from roadscale.networks import load_depth_model
from roadscale.networks.checkpoint import load_state_dict_file
from roadscale.runs.inputs import input_sha256
from roadscale.training.losses import road_plane_loss

DRIVE = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0023_sync"
RTMONODEPTH = MODELS / "rtmonodepth-s" / "mono_640x192"
#: A tiny run on the real drive: three targets, batches of two.
TINY = ("--depth-model", RTMONODEPTH, "--samples", 3, "--batch-size", 2)


def _adapt(*args) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "roadscale", "adapt", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def _tensors(path):
    return {k: v for k, v in load_state_dict_file(path).items() if torch.is_tensor(v)}


def test_road_term_is_zero_at_the_offset_and_pulls_towards_it():
    """A level road at 2 units below the camera: the term is 0 at offset 2 and its gradient moves a
    road at 1.5 units down (towards 2)."""
    h, w = 48, 96
    K = np.array([[60.0, 0, w / 2], [0, 60.0, 10.0], [0, 0, 1]])
    v = np.arange(h, dtype=np.float64)[:, None].repeat(w, 1)
    rows_below = (v - K[1, 2]) / K[1, 1]
    road = rows_below > 0.2
    depth = np.where(road, 2.0 / np.maximum(rows_below, 1e-6), 10.0)
    inv_K = torch.from_numpy(np.linalg.inv(np.block([[K, np.zeros((3, 1))], [np.zeros((1, 3)), 1]])))
    normal = torch.tensor([[0.0, 1.0, 0.0]], dtype=torch.float64)
    mask = torch.from_numpy(road)[None, None].double()
    at = road_plane_loss(torch.from_numpy(depth)[None, None], inv_K[None], mask, normal, 2.0)
    assert float(at) == pytest.approx(0.0, abs=1e-12)
    shallow = torch.from_numpy(depth * 0.75)[None, None].requires_grad_()
    loss = road_plane_loss(shallow, inv_K[None], mask, normal, 2.0)
    assert float(loss.detach()) == pytest.approx(math.log(0.75) ** 2, rel=1e-9)
    loss.backward()
    assert float(shallow.grad.sum()) < 0  # more depth lowers the loss
    none = road_plane_loss(shallow, inv_K[None], mask * 0, normal, 2.0)
    assert float(none.detach()) == 0.0


@requires_shared
def test_still_frames_are_told_from_moving_ones_on_real_frames():
    frames = [
        np.asarray(Image.open(p).convert("RGB")) for p in sorted((DRIVE / "image_02" / "data").glob("*.png"))
    ]
    moving = [still_difference(frames[i - 1], frames[i + 1]) for i in range(1, len(frames) - 1)]
    assert min(moving) > 3 * MIN_MOTION
    assert still_difference(frames[0], frames[0]) == 0.0


@requires_shared
@pytest.mark.slow
def test_adapt_on_a_real_drive_writes_a_checkpoint_predict_takes(tmp_path):
    out = tmp_path / "adapted"
    done = _adapt(DRIVE, "-o", out, *TINY, "--steps", 2, "--pose-warmup", 1)
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "adapted.json").read_text())
    assert record["steps"] == 2 and record["pose_warmup"] == 1
    images = sorted((DRIVE / "image_02" / "data").glob("*.png"))
    assert {i["sha256"] for i in record["inputs"]} == {input_sha256(p) for p in images}
    assert record["frames"]["samples"] == 3 and record["camera"]["width"] == 1242
    assert record["road_weight"] > 0 and record["road_offset"] > 0
    stored = sorted((out / "work" / "frames").rglob("image_02/data/*.jpg"))
    assert stored and all(Image.open(p).size == (640, 192) for p in stored)  # the network's grid
    model = load_depth_model(out)
    assert (model.height, model.width, model.arch) == (192, 640, "rtmonodepth-s")
    before, after = _tensors(RTMONODEPTH / "depth.pth"), _tensors(out / "depth.pth")
    assert any(not torch.equal(before[k], after[k].to(before[k].dtype)) for k in before)  # it learnt
    assert len(list((out / "work" / "train" / "models").glob("weights_*"))) == 1  # one kept
    pred = tmp_path / "pred"
    intrinsics = "721.5,721.5,609.6,172.9"
    argv = ["predict", str(images[0]), "--depth-model", str(out), "--intrinsics", intrinsics, "-o", str(pred)]
    assert main(argv) == 0
    assert (pred / "depth").is_dir()


def _synthetic_video(path, frames, speed=1.0):
    from roadscale.io.video import write_mp4
    from roadscale.synth import SynthWorld

    world = SynthWorld(seed=321, speed=speed)
    write_mp4(path, [world.render(k, (96, 320), lidar=False).rgb for k in range(frames)], fps=10.0, crf=18)


def _camera(path):
    from roadscale.camera import Camera, write_camera_file
    from roadscale.geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED, intrinsics_from_normalized

    write_camera_file(
        path, Camera.from_K(intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, (96, 320)), (96, 320))
    )


@pytest.fixture(scope="module")
def synthetic_drive(tmp_path_factory):
    """An 8-frame synthetic drive as an MP4 and its camera file; the shipped network's options."""
    root = tmp_path_factory.mktemp("drive")
    _synthetic_video(root / "drive.mp4", 8)
    _camera(root / "cam.yaml")
    return root / "drive.mp4", ["--camera", root / "cam.yaml", "--depth-model", "shipped"]


@pytest.mark.slow
def test_adapt_learns_from_a_synthetic_video_with_the_shipped_network(tmp_path, synthetic_drive):
    video, options = synthetic_drive
    out = tmp_path / "adapted"
    done = _adapt(video, *options, "-o", out, "--steps", 2, "--pose-warmup", 1)
    assert done.returncode == 0, done.stderr
    assert "6 training targets from 8 frames" in done.stdout
    model = load_depth_model(out)
    assert (model.height, model.width) == (64, 192)


@pytest.mark.slow
def test_the_pose_warmup_leaves_the_depth_network_as_it_was(tmp_path, synthetic_drive):
    from roadscale.pretrained import shipped_model_folder

    video, options = synthetic_drive
    out = tmp_path / "warm"
    done = _adapt(video, *options, "-o", out, "--steps", 1, "--pose-warmup", 1, "--road-weight", 0)
    assert done.returncode == 0, done.stderr
    before, after = _tensors(shipped_model_folder() / "depth.pth"), _tensors(out / "depth.pth")
    assert all(torch.equal(before[k], after[k].to(before[k].dtype)) for k in before)
    assert _tensors(out / "pose.pth")  # the pose network, trained, is in the checkpoint


@pytest.mark.slow
def test_a_resumed_adapt_ends_where_an_uninterrupted_one_does(tmp_path, synthetic_drive):
    video, options = synthetic_drive
    common = [*options, "--pose-warmup", 1]
    whole = _adapt(video, "-o", tmp_path / "whole", "--steps", 3, *common)
    assert whole.returncode == 0, whole.stderr
    first = _adapt(video, "-o", tmp_path / "parts", "--steps", 2, *common)
    assert first.returncode == 0, first.stderr
    again = _adapt(video, "-o", tmp_path / "parts", "--steps", 3, "--resume", *common)
    assert again.returncode == 0, again.stderr
    assert "reusing the prepared frames" in again.stdout
    a, b = _tensors(tmp_path / "whole" / "depth.pth"), _tensors(tmp_path / "parts" / "depth.pth")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    last = _tensors(tmp_path / "whole" / "work" / "train" / "models" / "weights_3" / "depth.pth")
    assert all(torch.equal(a[k], last[k]) for k in a)  # the checkpoint is the run's last state


def test_refusals_are_one_line_and_write_nothing(tmp_path, capfd):
    _synthetic_video(tmp_path / "two.mp4", 2)
    _camera(tmp_path / "cam.yaml")
    base = ["adapt", "--camera", str(tmp_path / "cam.yaml"), "--depth-model", "shipped", "--steps", "1"]
    cases = [
        ([str(tmp_path / "two.mp4"), "--pose-warmup", "1"], "shorter than three frames"),
        ([str(tmp_path / "two.mp4")], "--pose-warmup"),  # the shipped network has no pose network
        ([str(tmp_path / "two.mp4"), "--pose-warmup", "1", "--steps", "0", "--minutes", "0"], "budget"),
    ]
    for extra, fragment in cases:
        out = tmp_path / "out"
        assert main([*base, "-o", str(out), *extra]) == 2
        assert_one_line_refusal(capfd.readouterr(), fragment)
        assert not out.exists()
    still = tmp_path / "still"
    still.mkdir()
    frame = np.full((96, 320, 3), 120, np.uint8)
    frame[50:, :] = 60
    for k in range(5):
        Image.fromarray(frame).save(still / f"{k:010d}.png")
    shutil.copy(tmp_path / "cam.yaml", still / "camera.yaml")
    out = tmp_path / "out"
    assert main(["adapt", str(still), "--depth-model", "shipped", "--pose-warmup", "1", "-o", str(out)]) == 2
    assert_one_line_refusal(capfd.readouterr(), "stood still")
    assert not out.exists()
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n")
    _synthetic_video(tmp_path / "drive.mp4", 4)
    assert (
        main(
            [
                "adapt",
                str(tmp_path / "drive.mp4"),
                "--camera",
                str(wrong),
                "--depth-model",
                "shipped",
                "--pose-warmup",
                "1",
                "-o",
                str(out),
            ]
        )
        == 2
    )
    err = capfd.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert not out.exists()
