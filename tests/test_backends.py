"""Inference backends: ONNX Runtime and OpenVINO give torch's outputs within 1e-4, on real weights."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import KITTI_RAW, MODELS, requires_shared

from roadscale.errors import InputError
from roadscale.io import read_rgb
from roadscale.networks import DepthModel, build_depth_networks, load_depth_model
from roadscale.networks.backends import available_backends, compile_depth_model, default_backend

RTMONO = MODELS / "rtmonodepth-s" / "mono_640x192"
FRAMES = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
ESPNETV2 = MODELS / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"


def test_the_default_on_cpu_is_the_fastest_installed_and_torch_on_a_gpu():
    assert set(available_backends()) == {"torch", "onnx", "openvino"}  # the test extra installs them
    assert default_backend("cpu") == "openvino" and default_backend("cuda") == "torch"


@requires_shared
@pytest.mark.parametrize("backend", ["onnx", "openvino"])
def test_rt_monodepth_s_on_each_backend_matches_torch(backend):
    images = np.stack([read_rgb(FRAMES / f"00000000{i:02d}.png") for i in (3, 17)])
    reference = load_depth_model(RTMONO).predict_disparity(images)
    model = compile_depth_model(load_depth_model(RTMONO), backend)
    assert model.backend == backend
    out = model.predict_disparity(images)
    assert out.shape == reference.shape == (2, 192, 640)
    assert np.abs(out - reference).max() < 1e-4


@pytest.mark.parametrize("backend", ["onnx", "openvino"])
def test_a_monodepth2_resnet18_on_each_backend_matches_torch(backend):
    torch.manual_seed(3)
    encoder, decoder = build_depth_networks("resnet18")
    model = DepthModel(encoder, decoder, 96, 320, "resnet18").eval()
    for m in model.modules():  # non-trivial batch-norm statistics, as trained weights have
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
    images = np.random.default_rng(0).integers(0, 256, (3, 96, 320, 3), dtype=np.uint8)
    reference = model.predict_disparity(images)
    out = compile_depth_model(model, backend).predict_disparity(images)
    assert np.abs(out - reference).max() < 1e-4


@requires_shared
def test_espnetv2_on_openvino_matches_torch_and_onnx_says_what_to_use():
    from roadscale.networks.segmentation import load_road_model

    image = read_rgb(FRAMES / "0000000005.png")
    reference = load_road_model(f"espnetv2:{ESPNETV2}").logits(image)
    logits = load_road_model(f"espnetv2:{ESPNETV2}", backend="openvino").logits(image)
    assert float((logits - reference).abs().max()) < 1e-4
    with pytest.raises(InputError, match="use --backend openvino or torch"):
        load_road_model(f"espnetv2:{ESPNETV2}", backend="onnx")


@requires_shared
def test_export_onnx_writes_a_file_any_runtime_loads(tmp_path):
    import onnxruntime as ort

    out = tmp_path / "rtmono.onnx"
    proc = subprocess.run([sys.executable, "-m", "roadscale", "export-onnx", "--depth-model", str(RTMONO),
                           "-o", str(out)], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "matches torch within" in proc.stdout
    image = read_rgb(FRAMES / "0000000009.png")
    model = load_depth_model(RTMONO)
    from roadscale.networks.models import images_to_tensor

    x = images_to_tensor(image[None], (192, 640)).numpy()
    onnx_out = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(None, {"input": x})[0]
    assert np.abs(onnx_out[:, 0] - model.predict_disparity(image[None])).max() < 1e-4


@pytest.mark.parametrize("backend", ["onnx", "openvino"])
def test_a_damaged_cache_entry_is_converted_again_and_gives_the_same_depth(backend, tmp_path, monkeypatch):
    """A conversion cut short by a full disk (or changed since) must not break every later run."""
    from roadscale.pretrained import load_shipped_depth_model

    monkeypatch.setenv("ROADSCALE_CACHE", str(tmp_path / "cache"))
    images = np.random.default_rng(0).integers(0, 255, (2, 64, 192, 3), dtype=np.uint8)
    reference = compile_depth_model(load_shipped_depth_model(), backend).predict_disparity(images)
    weights = [p for p in (tmp_path / "cache").rglob("*") if p.suffix in (".onnx", ".bin")]
    assert len(weights) == 1
    weights[0].write_bytes(weights[0].read_bytes()[:1000])  # cut off
    said = []
    model = compile_depth_model(load_shipped_depth_model(), backend, say=said.append)
    assert len(said) == 1 and "failed its check" in said[0] and "converting the network again" in said[0]
    np.testing.assert_array_equal(model.predict_disparity(images), reference)
    assert weights[0].stat().st_size > 1000  # rebuilt whole
    said.clear()
    compile_depth_model(load_shipped_depth_model(), backend, say=said.append)
    assert said == []  # a sound entry is used as it is
