"""The training recipe: losses by hand, view synthesis, a few real steps, DDP, checkpoints, resume."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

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
