"""The training recipe: losses by hand, view synthesis, a few real steps, DDP, checkpoints, resume."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import ROOT

from roadscale.networks import load_depth_model
from roadscale.synth import write_sequence
from roadscale.training import TrainConfig, Trainer, compute_losses
from roadscale.training.geometry import transformation_from_parameters, warp
from roadscale.training.losses import (
    min_reprojection_with_automask,
    photometric_loss,
    smoothness_loss,
    ssim_loss,
)

C1, C2 = 0.01**2, 0.03**2


def test_ssim_of_constant_images_by_hand():
    a, b = 0.2, 0.5
    x, y = torch.full((1, 3, 5, 6), a), torch.full((1, 3, 5, 6), b)
    expected = (1 - (2 * a * b + C1) * C2 / ((a * a + b * b + C1) * C2)) / 2
    torch.testing.assert_close(ssim_loss(x, y), torch.full((1, 3, 5, 6), expected))
    z = torch.rand(1, 3, 8, 8, generator=torch.Generator().manual_seed(0))
    assert ssim_loss(z, z).abs().max() < 1e-5


def test_ssim_window_is_3x3_with_reflection():
    # One bright pixel in a corner: reflection (not replication) mirrors the window about the edge
    # pixel, so the corner's 3x3 window holds it once; replicate padding would hold it 4 times.
    x = torch.zeros(1, 1, 4, 4)
    x[0, 0, 0, 0] = 0.9
    y = torch.zeros(1, 1, 4, 4)
    mu_x = 0.9 / 9
    sigma_x = 0.81 / 9 - mu_x**2
    expected = (1 - (C1 * C2) / ((mu_x**2 + C1) * (sigma_x + C2))) / 2
    assert ssim_loss(x, y)[0, 0, 0, 0].item() == pytest.approx(expected, rel=1e-5)


def test_photometric_loss_weights():
    x, y = torch.full((1, 3, 4, 4), 0.3), torch.full((1, 3, 4, 4), 0.4)
    ssim = (1 - (2 * 0.3 * 0.4 + C1) / (0.3**2 + 0.4**2 + C1)) / 2
    expected = 0.85 * ssim + 0.15 * 0.1
    torch.testing.assert_close(photometric_loss(x, y), torch.full((1, 1, 4, 4), expected))


def _K(h, w, f=50.0):
    K = torch.eye(4)[None]
    K[0, 0, 0], K[0, 1, 1], K[0, 0, 2], K[0, 1, 2] = f, f, (w - 1) / 2, (h - 1) / 2
    return K, torch.inverse(K)


def test_identity_warp_returns_the_source():
    source = torch.rand(1, 3, 12, 16, generator=torch.Generator().manual_seed(1))
    K, inv_K = _K(12, 16)
    out = warp(source, torch.full((1, 1, 12, 16), 7.0), K, inv_K, torch.eye(4)[None])
    torch.testing.assert_close(out, source, atol=1e-5, rtol=0)


def test_translation_warp_shifts_by_f_t_over_z():
    h, w, f, depth, tx = 10, 40, 50.0, 10.0, 0.4  # shift = f * tx / z = 2 pixels
    ramp = torch.arange(w, dtype=torch.float32).repeat(h, 1)[None, None] / w
    K, inv_K = _K(h, w, f)
    T = transformation_from_parameters(torch.zeros(1, 1, 3), torch.tensor([[[tx, 0.0, 0.0]]]))
    out = warp(ramp, torch.full((1, 1, h, w), depth), K, inv_K, T)
    torch.testing.assert_close(out[..., : w - 3], ramp[..., 2 : w - 1], atol=1e-5, rtol=0)


def test_rotation_from_axisangle_matches_rodrigues():
    v = torch.tensor([[[0.1, -0.2, 0.3]]])
    T = transformation_from_parameters(v, torch.zeros(1, 1, 3))
    theta = v.norm()
    k = v[0, 0] / theta
    Kx = torch.tensor([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = torch.eye(3) + torch.sin(theta) * Kx + (1 - torch.cos(theta)) * Kx @ Kx
    torch.testing.assert_close(T[0, :3, :3], R, atol=1e-6, rtol=0)
    inv = transformation_from_parameters(v, torch.tensor([[[1.0, 2.0, 3.0]]]), invert=True)
    fwd = transformation_from_parameters(v, torch.tensor([[[1.0, 2.0, 3.0]]]))
    torch.testing.assert_close(inv[0] @ fwd[0], torch.eye(4), atol=1e-6, rtol=0)


def test_automask_prefers_the_identity_for_a_static_scene():
    g = torch.Generator().manual_seed(2)
    target = torch.rand(1, 3, 8, 8, generator=g)
    garbage = torch.rand(1, 3, 8, 8, generator=g)
    loss, won = min_reprojection_with_automask(target, [garbage, garbage], [target, target], generator=g)
    assert not won.any() and loss.item() < 1e-4
    loss, won = min_reprojection_with_automask(target, [target, garbage], [garbage, garbage], generator=g)
    assert won.all() and loss.item() < 1e-4
    per_pixel_min, _ = min_reprojection_with_automask(target, [garbage, target], None)
    assert per_pixel_min.item() < 1e-5  # the minimum over sources, not their mean


def test_smoothness_by_hand():
    disp = torch.tensor([[[[1.0, 2.0], [3.0, 4.0]]]])
    flat = torch.zeros(1, 3, 2, 2)
    assert smoothness_loss(disp, flat).item() == pytest.approx((1.0 + 2.0) / 2.5)
    edge = torch.zeros(1, 3, 2, 2)
    edge[..., 1] = 1.0  # an image edge between the columns
    expected = (1.0 * math.exp(-1.0)) / 2.5 + 2.0 / 2.5
    assert smoothness_loss(disp, edge).item() == pytest.approx(expected)


@pytest.fixture(scope="module")
def tiny_synth(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    write_sequence(root, seed=9, frames=10, shape=(64, 192), workers=1)
    return root


def _config(root, out, **kw):
    defaults = dict(data_path=str(root), split=str(root / "splits" / "synth_0009.txt"), out=str(out),
                    height=64, width=192, batch_size=2, num_epochs=1, log_frequency=1, augment=False,
                    seed=0)  # fmt: skip
    defaults.update(kw)
    return TrainConfig(**defaults)


def test_a_few_steps_reduce_the_loss(tiny_synth, tmp_path):
    torch.manual_seed(0)
    trainer = Trainer(_config(tiny_synth, tmp_path, max_steps=1, learning_rate=2e-4))
    batch = torch.utils.data.default_collate([trainer.dataset[i] for i in range(2)])

    def loss_now():
        with torch.no_grad():
            disparities, poses = trainer.system(batch)
            return compute_losses(batch, disparities, poses, trainer.config)["loss"].item()

    before = loss_now()
    for _ in range(8):
        disparities, poses = trainer.system(batch)
        loss = compute_losses(batch, disparities, poses, trainer.config)["loss"]
        trainer.optimizer.zero_grad()
        loss.backward()
        trainer.optimizer.step()
    assert loss_now() < 0.9 * before


def test_checkpoint_round_trip_and_resume(tiny_synth, tmp_path):
    trainer = Trainer(_config(tiny_synth, tmp_path, max_steps=2, num_epochs=3))
    trainer.train()
    folder = tmp_path / "models" / "weights_1"
    assert {p.name for p in folder.iterdir()} >= {"encoder.pth", "depth.pth", "pose_encoder.pth", "pose.pth",
                                                   "adam.pth", "trainer_state.json"}  # fmt: skip
    loaded = load_depth_model(folder)  # the official layout: predict and evaluate load it
    x = torch.rand(1, 3, 64, 192)
    trainer.system.eval()
    with torch.no_grad():
        torch.testing.assert_close(loaded.forward(x)[0], trainer.depth_model().forward(x)[0])
    state = json.loads((folder / "trainer_state.json").read_text())
    assert state["step"] == 2 and state["epoch"] == 1
    resumed = Trainer(_config(tiny_synth, tmp_path, max_steps=4, num_epochs=3), resume=True)
    assert resumed.step == 2 and resumed.epoch == 1
    assert resumed.optimizer.state_dict()["state"], "Adam's moments are restored"
    with torch.no_grad():
        torch.testing.assert_close(resumed.depth_model().forward(x)[0], loaded.forward(x)[0])
    resumed.train()
    assert resumed.step == 4
    rows = (tmp_path / "log.csv").read_text().splitlines()
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    assert steps[-1] == 4 and 3 in steps  # the count went on from 2


def test_learning_rate_decays_by_step(tiny_synth, tmp_path):
    trainer = Trainer(_config(tiny_synth, tmp_path, max_steps=100, num_epochs=3, scheduler_step_size=2,
                              batch_size=8))  # one step per epoch  # fmt: skip
    trainer.train()
    assert trainer.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)


def test_resume_follows_the_configs_schedule(tiny_synth, tmp_path):
    # Two epochs of one step with a decay every epoch, then resumed with a decay every 4 epochs:
    # the learning rate is where the new schedule puts epoch 2 (no decay yet), and decays at 4.
    Trainer(_config(tiny_synth, tmp_path, max_steps=2, num_epochs=2, scheduler_step_size=1,
                    batch_size=8)).train()  # fmt: skip
    resumed = Trainer(_config(tiny_synth, tmp_path, max_steps=100, num_epochs=5, scheduler_step_size=4,
                              batch_size=8), resume=True)  # fmt: skip
    assert resumed.epoch == 2
    assert resumed.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    resumed.train()
    assert resumed.epoch == 5
    assert resumed.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)


def test_two_process_ddp_keeps_replicas_identical(tiny_synth, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29517",
           "-m", "roadscale", "train", "--data-path", str(tiny_synth),
           "--split", str(tiny_synth / "splits" / "synth_0009.txt"), "--out", str(out),
           "--height", "64", "--width", "192", "--batch-size", "2", "--max-steps", "3",
           "--device", "cpu"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    sums = [json.loads((out / f"checksum_rank{r}.json").read_text()) for r in (0, 1)]
    assert sums[0]["step"] == sums[1]["step"] == 3
    assert sums[0]["checksum"] == sums[1]["checksum"]
    assert np.isfinite(sums[0]["checksum"])


def test_forward_pose_init_starts_driving_forward():
    from roadscale.training.trainer import MonoDepthSystem

    torch.manual_seed(0)
    plain = MonoDepthSystem("rtmonodepth-s")
    forward = MonoDepthSystem("rtmonodepth-s", pose_init_forward=0.05)
    frames = {("color_aug", f, 0): torch.rand(1, 3, 64, 192) for f in (0, -1, 1)}
    forward.eval(), plain.eval()
    with torch.no_grad():
        _, poses = forward(frames)
        _, plain_poses = plain(frames)
    # Target -> source: the next frame is ahead (points come closer: -Z), the previous one behind (+Z).
    assert poses[1][0, 2, 3].item() < -0.03 and poses[-1][0, 2, 3].item() > 0.03
    assert abs(plain_poses[1][0, 2, 3].item()) < 0.02


@pytest.fixture(scope="module")
def wide_synth(tmp_path_factory):
    """A 16:9 camera mounted 3 deg down at 1.3 m: another camera's drive, with its camera.yaml."""
    from roadscale.camera import Camera

    root = tmp_path_factory.mktemp("wide")
    camera = Camera(110.0, 110.0, 111.5, 62.5, 224, 126, camera_height=1.3, pitch_deg=3.0)
    write_sequence(root, seed=11, frames=6, camera=camera, workers=1)
    return root, camera


def test_crop_framing_trains_each_drive_as_predict_frames_it(wide_synth, tmp_path):
    from PIL import Image

    from roadscale.camera import Framing, read_camera_file
    from roadscale.training.data import MonoDataset

    root, camera = wide_synth
    entries = read_split_file_of(root, 11)
    drive_camera = read_camera_file(root / entries[0].folder / "camera.yaml")
    assert drive_camera.K.tolist() == camera.K.tolist() and drive_camera.pitch_deg == 3.0
    assert drive_camera.camera_height == 1.3 and drive_camera.size == camera.size
    data = MonoDataset(entries, root, 64, 192, scales=(0, 1), augment=False, framing="crop")
    view = Framing((64, 192), "crop").view(camera)  # what predict --framing crop shows the network
    sample = data[0]
    np.testing.assert_allclose(sample[("K", 0)][:3, :3].numpy(), view.K, rtol=1e-6)
    np.testing.assert_allclose(sample[("K", 1)][:2, :3].numpy(), view.K[:2] / 2, rtol=1e-6)
    image = np.asarray(Image.open(data.frames.image_path(data.samples[0])).convert("RGB"))
    expected = view.to_grid(view.window(image))
    got = (sample[("color", 0, 0)].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    assert np.array_equal(got, expected)
    assert sample[("color", 0, 1)].shape == (3, 32, 96)
    squashed = MonoDataset(entries, root, 64, 192, scales=(0,), augment=False)  # Monodepth2's: whole image
    assert squashed[0][("K", 0)][1, 1] < 0.7 * sample[("K", 0)][1, 1]  # 126 rows squashed, 75 cropped


def read_split_file_of(root, seed):
    from roadscale.kitti import read_split_file

    return read_split_file(root / "splits" / f"synth_{seed:04d}.txt")


def test_init_depth_starts_from_a_checkpoint_and_validates_in_its_framing(wide_synth, tmp_path):
    from roadscale.pretrained import shipped_model_folder

    root, _ = wide_synth
    split = str(root / "splits" / "synth_0011.txt")
    config = _config(root, tmp_path, split=split, val_split=split, framing="crop", max_steps=1,
                     init_depth=str(shipped_model_folder()))  # fmt: skip
    trainer = Trainer(config)
    shipped = load_depth_model(shipped_model_folder())
    x = torch.rand(1, 3, 64, 192)
    trainer.system.eval()
    with torch.no_grad():
        torch.testing.assert_close(trainer.depth_model().forward(x)[0], shipped.forward(x)[0].float())
    # The shipped network on a camera it never saw, in its crop window: a real Abs Rel, not NaN.
    assert 0.05 < trainer.validate() < 0.6
    with pytest.raises(Exception, match="framing"):
        TrainConfig(**{**config.as_dict(), "framing": "focal"}).validate()


def test_a_drive_without_its_camera_file_is_framed_by_its_calibration(tiny_synth, tmp_path):
    import shutil

    from roadscale.kitti import KittiFrames
    from roadscale.training.data import drive_camera

    entries = read_split_file_of(tiny_synth, 9)
    with_file = drive_camera(KittiFrames(entries, raw_root=tiny_synth), 0)
    copy = tmp_path / "copy"
    shutil.copytree(tiny_synth, copy)
    (copy / entries[0].folder / "camera.yaml").unlink()  # a KITTI raw drive has none
    frames = KittiFrames(entries, raw_root=copy)
    from_calibration = drive_camera(frames, 0, camera_height=1.5)
    np.testing.assert_allclose(from_calibration.K, frames.calibration(0).K)
    np.testing.assert_allclose(from_calibration.K, with_file.K, rtol=1e-9)
    assert from_calibration.size == with_file.size == (64, 192)
    assert (with_file.camera_height, from_calibration.camera_height) == (1.65, 1.5)
    assert from_calibration.pitch_deg == 0.0


def test_a_validation_split_without_its_images_is_refused_before_training(tiny_synth, tmp_path):
    from roadscale.io import InputError

    val = tmp_path / "val.txt"
    val.write_text("2030_01_01/2030_01_01_drive_0200_sync 0000000000 l\n")  # a drive not in the root
    with pytest.raises(InputError, match="drive_0200"):
        Trainer(_config(tiny_synth, tmp_path / "run", val_split=str(val)))
    assert not (tmp_path / "run").exists()


def _unchanged(before, module) -> bool:
    return all(torch.equal(a, b) for a, b in zip(before, module.parameters(), strict=True))


def test_freeze_depth_epochs_train_the_pose_network_only(tiny_synth, tmp_path):
    trainer = Trainer(_config(tiny_synth, tmp_path, max_steps=2, num_epochs=2, freeze_depth_epochs=1))
    depth_before = [p.detach().clone() for p in trainer.system.depth_decoder.parameters()]
    pose_before = [p.detach().clone() for p in trainer.system.pose_decoder.parameters()]
    trainer.train()
    assert trainer.step == 2 and trainer.epoch == 1
    assert _unchanged(depth_before, trainer.system.depth_decoder)
    assert not _unchanged(pose_before, trainer.system.pose_decoder)
    thawed = Trainer(_config(tiny_synth, tmp_path / "b", max_steps=1, freeze_depth_epochs=0))
    depth_before = [p.detach().clone() for p in thawed.system.depth_decoder.parameters()]
    thawed.train()
    assert not _unchanged(depth_before, thawed.system.depth_decoder)


def test_a_drive_camera_with_lens_distortion_is_refused(tiny_synth, tmp_path):
    import shutil

    from roadscale.camera import Camera, read_camera_file, write_camera_file
    from roadscale.io import InputError
    from roadscale.kitti import KittiFrames
    from roadscale.training.data import drive_camera

    copy = tmp_path / "copy"
    shutil.copytree(tiny_synth, copy)
    entries = read_split_file_of(copy, 9)
    path = copy / entries[0].folder / "camera.yaml"
    camera = read_camera_file(path)
    K = camera.K
    distorted = Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], 192, 64, distortion=(-0.1, 0.01, 0.0, 0.0))
    write_camera_file(path, distorted)
    with pytest.raises(InputError, match="the lens has distortion; training takes rectified frames"):
        drive_camera(KittiFrames(entries, raw_root=copy), 0)


def test_the_many_camera_gpu_script_at_tiny_scale_writes_a_checkpoint_predict_loads(tmp_path):
    """scripts/train_many_cameras.py (issue 29 item 4), at the scale a CPU test allows: 2 cameras, one
    training and one held-out drive each, 10 steps; its checkpoint loads as predict loads it."""
    script = ROOT / "scripts" / "train_many_cameras.py"
    command = [sys.executable, str(script), "--out", str(tmp_path), "--cameras", "2", "--drives", "1",
               "--frames", "6", "--eval-frames", "6", "--size", "64x192", "--image-scale", "0.25",
               "--steps", "10", "--minutes", "0", "--batch-size", "2", "--workers", "1",
               "--device", "cpu"]  # fmt: skip
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] == 10 and set(summary["cameras"]) == {"kitti", "camera1"}
    for row in summary["cameras"].values():
        assert row["frames"] == 6 and math.isfinite(row["gt_median_abs_rel"])
    model = load_depth_model(summary["checkpoint"])
    disparity = model.predict_disparity(torch.rand(1, 3, 64, 192))
    assert (model.height, model.width) == (64, 192) and np.isfinite(disparity).all()
    assert "| kitti | 310x94 |" in proc.stdout


def test_the_progress_bar_shows_the_road_scale_spread():
    from roadscale.training.trainer import _bar_fields

    assert _bar_fields({"loss": 0.25})["loss"] == "0.2500" and "road scale spread" not in _bar_fields(
        {"loss": 0.25}
    )
    assert _bar_fields({"loss": 0.25, "road": math.log(1.05) ** 2})["road scale spread"] == "5.0%"
