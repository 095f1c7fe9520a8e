"""Say what was used: every input's camera as the run used it, in the manifest and the log, and a
warning once when it is far from the camera the depth network was trained on."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import run_predict
from PIL import Image

from roadscale.calibration.floors import DEFAULT_JITTER
from roadscale.camera import Camera, write_camera_file
from roadscale.camera.domain import domain_gap
from roadscale.camera.framing import Framing
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld
from roadscale.temporal import fuse_groups


def test_the_manifest_and_the_log_say_which_camera_and_which_defaults(tmp_path):
    full = Camera(600.0, 600.0, 479.5, 269.5, 960, 540, camera_height=1.5)
    world = SynthWorld(seed=322, camera_height=1.5)
    small = full.resized((270, 480))
    rgb = world.render(0, small.size, small.K, lidar=False).rgb
    (tmp_path / "frames").mkdir()
    Image.fromarray(rgb).save(tmp_path / "frames" / "a.png")
    # A calibration for 960x540 without a height, given 480x270 frames: two defaults, both said.
    (tmp_path / "cam.yaml").write_text("width: 960\nheight: 540\nfx: 600\nfy: 600\ncx: 479.5\ncy: 269.5\n")
    out = tmp_path / "out"
    common = ["--camera", tmp_path / "cam.yaml", "--depth-model", shipped_model_folder()]
    proc = run_predict(tmp_path / "frames", *common, "-o", out)
    assert proc.returncode == 0, proc.stderr
    said = " ".join(proc.stdout.split())  # the console wraps long lines
    assert "gives no camera height, so 1.65 m (KITTI's) is used" in said
    assert "is for 960x540 images; rescaled to the 480x270 frames" in said
    used = json.loads((out / "manifest.json").read_text())["cameras"]["a"]
    assert used["source"] == str(tmp_path / "cam.yaml")
    assert used["resized_from"] == [960, 540] and "camera_height" in used["nominal"]
    camera = used["camera"]
    assert (camera["width"], camera["fx"], camera["camera_height"]) == (480, 300.0, 1.65)
    assert used["grid"] == [64, 192] and used["framing"] == "crop" and len(used["window"]) == 4
    assert used["far_from_training"] == [] and used["interval_widening"] == 1.0
    # Given its height, nothing is said of it; a camera 1.2 m up and pitched 4 deg is far: one warning.
    again = run_predict(
        tmp_path / "frames", *common, "-o", tmp_path / "low", "--camera-height", "1.2", "--pitch", "4",
        "--temporal", "offline",
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    said = " ".join(again.stdout.split())
    assert "gives no camera height" not in said
    assert said.count("warning:") == 1 and "is far from the camera the depth network was trained on" in said
    assert "1.2 m above the road" in said and "4 deg off level" in said
    far = json.loads((tmp_path / "low" / "manifest.json").read_text())["cameras"]["a"]
    assert len(far["far_from_training"]) == 2 and far["interval_widening"] > 2.0  # 1.2 m: 2.6 floors
    # The sequence's fused interval takes the same widening: the camera's bias is on every frame.
    rows = json.loads((tmp_path / "low" / "calibration.json").read_text())
    widened = fuse_groups(rows, ["a"], "offline", DEFAULT_JITTER * far["interval_widening"])[0]
    plain = fuse_groups(rows, ["a"], "offline", DEFAULT_JITTER)[0]
    assert rows[0]["fused_scale_high"] == pytest.approx(widened.scale_high, rel=1e-5)  # 4 places
    assert widened.scale_high > plain.scale_high * 1.01


def test_the_domain_gap_names_each_difference_from_the_training_camera():
    kitti = Camera.from_K(np.array([[721.5, 0, 609.6], [0, 721.5, 172.9], [0, 0, 1]]), (375, 1242))
    grid = Framing((192, 640), "focal")
    assert not domain_gap(kitti, grid.view(kitti)).far  # the training camera itself
    narrow = Camera(3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056)
    gap = domain_gap(narrow, grid.view(narrow))
    assert gap.far and any("fills only" in d for d in gap.differences)
    cropped = Framing((192, 640), "crop")
    assert any("training focal length" in d for d in domain_gap(narrow, cropped.view(narrow)).differences)


def test_pixels_without_depth_are_black_in_the_picture(tmp_path):
    """A camera that sees its bonnet: the grid rows holding it have no depth, and vis/ shows them black."""
    camera = Camera(200.0, 200.0, 159.5, 47.5, 320, 96, camera_height=1.6, bonnet_row=80)
    world = SynthWorld(seed=323, camera_height=1.6)
    (tmp_path / "frames").mkdir()
    Image.fromarray(world.render(0, camera.size, camera.K, lidar=False).rgb).save(
        tmp_path / "frames" / "a.png"
    )
    write_camera_file(tmp_path / "frames" / "camera.yaml", camera)
    proc = run_predict(tmp_path / "frames", "--depth-model", shipped_model_folder(), "-o", tmp_path / "out",
                "--output-grid", "network")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    picture = np.asarray(Image.open(tmp_path / "out" / "vis" / "a.png"))
    depth = np.load(tmp_path / "out" / "depth" / "a.npy")
    assert picture.shape[:2] == depth.shape == (64, 192)
    no_depth = ~np.isfinite(depth)
    assert no_depth[-5:].all()  # the bonnet's rows
    assert (picture[no_depth] == 0).all() and (picture[~no_depth].max(axis=-1) > 0).mean() > 0.95
