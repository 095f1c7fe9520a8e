"""Depth and pose networks: the official checkpoint format, strict and safe loading, real weights."""

import pickle

import numpy as np
import pytest
import torch
from conftest import KITTI_RAW, MODELS, ROOT, requires_shared

from roadscale.networks import (
    CheckpointError,
    DepthModel,
    build_depth_networks,
    detect_architecture,
    load_depth_model,
    load_pose_model,
    new_pose_model,
    save_depth_model,
    save_pose_model,
)
from roadscale.networks.layers import disp_to_depth

# Entries of the official Monodepth2 mono_640x192 files (ResNet-18), as torchvision names them.
OFFICIAL_ENCODER = {
    "encoder.conv1.weight": (64, 3, 7, 7),
    "encoder.bn1.running_var": (64,),
    "encoder.layer1.0.conv1.weight": (64, 64, 3, 3),
    "encoder.layer2.0.downsample.0.weight": (128, 64, 1, 1),
    "encoder.layer2.0.downsample.1.running_mean": (128,),
    "encoder.layer4.1.bn2.weight": (512,),
    "encoder.fc.weight": (1000, 512),
    "encoder.fc.bias": (1000,),
}
OFFICIAL_DEPTH = {
    "decoder.0.conv.conv.weight": (256, 512, 3, 3),  # upconv(4, 0)
    "decoder.1.conv.conv.weight": (256, 512, 3, 3),  # upconv(4, 1): 256 + skip 256
    "decoder.8.conv.conv.weight": (16, 32, 3, 3),  # upconv(0, 0)
    "decoder.9.conv.conv.weight": (16, 16, 3, 3),  # upconv(0, 1): no skip at scale 0
    "decoder.10.conv.weight": (1, 16, 3, 3),  # dispconv 0
    "decoder.13.conv.weight": (1, 128, 3, 3),  # dispconv 3
    "decoder.13.conv.bias": (1,),
}
OFFICIAL_POSE_ENCODER = {
    "encoder.conv1.weight": (64, 6, 7, 7),
    "encoder.layer4.1.conv2.weight": (512, 512, 3, 3),
}
OFFICIAL_POSE = {
    "net.0.weight": (256, 512, 1, 1),
    "net.1.weight": (256, 256, 3, 3),
    "net.2.weight": (256, 256, 3, 3),
    "net.3.weight": (12, 256, 1, 1),
    "net.3.bias": (12,),
}


def _shapes(module):
    return {k: tuple(v.shape) for k, v in module.state_dict().items()}


def test_resnet18_files_have_the_official_keys_and_shapes():
    encoder, decoder = build_depth_networks("resnet18")
    enc, dec = _shapes(encoder), _shapes(decoder)
    for key, shape in OFFICIAL_ENCODER.items():
        assert enc[key] == shape, key
    for key, shape in OFFICIAL_DEPTH.items():
        assert dec[key] == shape, key
    assert len(enc) == 122  # 62 parameters + 60 BatchNorm buffers, as torchvision's resnet18
    assert len(dec) == 28
    pose = new_pose_model(18)
    for key, shape in OFFICIAL_POSE_ENCODER.items():
        assert _shapes(pose.encoder)[key] == shape
    assert _shapes(pose.decoder) == {**OFFICIAL_POSE, "net.0.bias": (256,), "net.1.bias": (256,),
                                     "net.2.bias": (256,)}  # fmt: skip


def test_resnet50_channels():
    encoder, decoder = build_depth_networks("resnet50")
    assert encoder.num_ch_enc == [64, 256, 512, 1024, 2048]
    assert _shapes(encoder)["encoder.layer1.0.conv3.weight"] == (256, 64, 1, 1)
    assert _shapes(decoder)["decoder.1.conv.conv.weight"] == (256, 256 + 1024, 3, 3)
    feats = encoder(torch.rand(1, 3, 64, 128))
    assert [f.shape[1] for f in feats] == [64, 256, 512, 1024, 2048]


@pytest.mark.parametrize("arch", ["resnet18", "resnet50", "rtmonodepth-s"])
def test_save_load_round_trip_gives_the_same_disparity(tmp_path, arch):
    torch.manual_seed(0)
    encoder, decoder = build_depth_networks(arch)
    model = DepthModel(encoder, decoder, 96, 320, arch).eval()
    save_depth_model(tmp_path, model)
    state = torch.load(tmp_path / "encoder.pth", weights_only=True)
    assert (state["height"], state["width"], state["use_stereo"]) == (96, 320, False)
    loaded = load_depth_model(tmp_path)
    assert loaded.arch == arch and (loaded.height, loaded.width) == (96, 320)
    x = torch.rand(2, 3, 96, 320)
    with torch.no_grad():
        a, b = model.forward(x), loaded.forward(x)
    scales = {"rtmonodepth-s": [0, 1, 2]}.get(arch, [0, 1, 2, 3])
    assert sorted(a) == scales
    for s in scales:
        assert a[s].shape == (2, 1, 96 // 2**s, 320 // 2**s)
        torch.testing.assert_close(a[s], b[s], rtol=0, atol=0)


def test_half_precision_checkpoint_is_half_the_size_and_loads_as_float32(tmp_path):
    torch.manual_seed(0)
    model = DepthModel(*build_depth_networks("rtmonodepth-s"), 96, 320, "rtmonodepth-s").eval()
    save_depth_model(tmp_path / "full", model)
    save_depth_model(tmp_path / "half", model, half=True)
    for name in ("encoder.pth", "depth.pth"):
        ratio = (tmp_path / "half" / name).stat().st_size / (tmp_path / "full" / name).stat().st_size
        assert 0.45 < ratio < 0.6, name
    loaded = load_depth_model(tmp_path / "half")
    assert all(p.dtype == torch.float32 for p in loaded.parameters())
    x = torch.rand(1, 3, 96, 320)
    with torch.no_grad():
        a, b = model.forward(x)[0], loaded.forward(x)[0]
    assert not torch.equal(a, b)  # the weights were rounded
    torch.testing.assert_close(b, a, rtol=5e-3, atol=1e-4)


def test_pose_round_trip(tmp_path):
    torch.manual_seed(1)
    pose = new_pose_model(18)
    save_pose_model(tmp_path, pose)
    loaded = load_pose_model(tmp_path)
    pair = torch.rand(1, 6, 64, 192)
    pose.encoder.eval(), pose.decoder.eval(), loaded.encoder.eval(), loaded.decoder.eval()
    with torch.no_grad():
        (a1, t1), (a2, t2) = pose.forward(pair), loaded.forward(pair)
    assert a1.shape == (1, 2, 1, 3) and t1.shape == (1, 2, 1, 3)
    torch.testing.assert_close(a1, a2)
    torch.testing.assert_close(t1, t2)


def test_disp_to_depth_range():
    scaled, depth = disp_to_depth(np.array([0.0, 1.0]))
    np.testing.assert_allclose(scaled, [0.01, 10.0])
    np.testing.assert_allclose(depth, [100.0, 0.1])


def test_bad_checkpoints_are_named(tmp_path):
    encoder, decoder = build_depth_networks("resnet18")
    model = DepthModel(encoder, decoder, 64, 192, "resnet18")
    save_depth_model(tmp_path, model)
    with pytest.raises(CheckpointError, match="checkpoint folder not found"):
        load_depth_model(tmp_path / "nope")
    (tmp_path / "depth.pth").unlink()
    with pytest.raises(CheckpointError, match="depth.pth: checkpoint file not found"):
        load_depth_model(tmp_path)
    state = decoder.state_dict()
    state.pop("decoder.3.conv.conv.bias")
    state["decoder.3.extra"] = torch.zeros(1)
    state["decoder.10.conv.weight"] = torch.zeros(1, 8, 3, 3)
    torch.save(state, tmp_path / "depth.pth")
    with pytest.raises(CheckpointError) as err:
        load_depth_model(tmp_path)
    message = str(err.value)
    assert "missing: decoder.3.conv.conv.bias" in message
    assert "unexpected: decoder.3.extra" in message
    assert "wrong shape: decoder.10.conv.weight (1, 8, 3, 3) != (1, 16, 3, 3)" in message
    (tmp_path / "depth.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a loadable"):
        load_depth_model(tmp_path)
    with pytest.raises(CheckpointError, match="not rtmonodepth-s"):
        save_depth_model(tmp_path, model) or load_depth_model(tmp_path, arch="rtmonodepth-s")


class _Exploit:
    def __reduce__(self):
        return (print, ("this ran at load time",))


def test_a_checkpoint_cannot_run_code(tmp_path):
    encoder, decoder = build_depth_networks("resnet18")
    save_depth_model(tmp_path, DepthModel(encoder, decoder, 64, 192, "resnet18"))
    state = torch.load(tmp_path / "depth.pth", weights_only=True)
    state["payload"] = _Exploit()
    with open(tmp_path / "depth.pth", "wb") as f:
        torch.save(state, f, pickle_module=pickle)
    with pytest.raises(CheckpointError, match="weights-only"):
        load_depth_model(tmp_path)


def test_architecture_comes_from_the_keys_not_the_folder_name(tmp_path):
    encoder, decoder = build_depth_networks("rtmonodepth-s")
    folder = tmp_path / "mono_resnet50_640x192"  # a misleading name
    save_depth_model(folder, DepthModel(encoder, decoder, 192, 640, "rtmonodepth-s"))
    assert load_depth_model(folder).arch == "rtmonodepth-s"
    with pytest.raises(CheckpointError, match="unknown encoder"):
        detect_architecture({"backbone.stem.weight": torch.zeros(1)})


@requires_shared
def test_rtmonodepth_s_real_weights_on_drive_0023():
    from roadscale.kitti import KittiFrames, read_split_file
    from roadscale.metrics import evaluate_scaled, median_scale, resize_prediction

    model = load_depth_model(MODELS / "rtmonodepth-s" / "mono_640x192")
    assert model.arch == "rtmonodepth-s" and (model.height, model.width) == (192, 640)
    assert sum(p.numel() for p in model.parameters()) == pytest.approx(1.23e6, rel=0.02)
    entries = [e for e in read_split_file(ROOT / "splits" / "shared_frames.txt") if "0023" in e.folder]
    frames = KittiFrames(entries, KITTI_RAW)
    errors, ratios = [], []
    for i in range(len(entries)):
        depth = model.predict_depth(frames.image(i))[0]
        gt, _ = frames.ground_truth(i)
        pred = resize_prediction(depth, gt.shape)
        ratios.append(median_scale(gt, pred))
        errors.append(evaluate_scaled(gt, pred, ratios[-1]).abs_rel)
    assert np.mean(errors) == pytest.approx(0.128, abs=0.005)  # the original code gives ~0.128
    assert 14.5 < np.median(ratios) < 16.5


def test_a_loaded_pose_model_is_in_eval_mode(tmp_path):
    # BatchNorm on batch statistics (training mode) changes the pose by as much as the pose itself.
    torch.manual_seed(2)
    pose = new_pose_model(18)
    with torch.no_grad():  # give the running statistics values unlike a batch's own
        for m in pose.encoder.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    save_pose_model(tmp_path, pose)
    loaded = load_pose_model(tmp_path)
    assert not any(m.training for m in [*loaded.encoder.modules(), *loaded.decoder.modules()])
    pair = torch.rand(2, 6, 64, 192)
    with torch.no_grad():
        eval_out = loaded.forward(pair)[1]
        reference = pose.eval().forward(pair)[1]
        train_out = load_pose_model(tmp_path).train().forward(pair)[1]
    torch.testing.assert_close(eval_out, reference)
    assert not torch.allclose(eval_out, train_out)


def test_first_argmax_is_numpy_s_argmax_with_ties():
    from roadscale.networks.segmentation.road import first_argmax

    rng = np.random.default_rng(0)
    scores = rng.standard_normal((4, 64, 96)).astype(np.float32)
    scores[1, ::3] = scores[0, ::3]  # ties: the first class wins, as in argmax
    scores[3, ::5] = scores[2, ::5]
    scores[:, ::7, ::7] = 1.0
    labels = first_argmax(scores)
    assert labels.dtype == np.uint8 and np.array_equal(labels, scores.argmax(0))
