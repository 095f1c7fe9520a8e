"""`roadscale predict` as a real process: real frames end to end, and bad input."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import KITTI_OBJECT, KITTI_RAW, MODELS, requires_shared
from PIL import Image

from roadscale.networks import DepthModel, build_depth_networks, save_depth_model

DRIVE23 = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0023_sync"
RTMONO = MODELS / "rtmonodepth-s" / "mono_640x192"


def _run(*args):
    return subprocess.run([sys.executable, "-m", "roadscale", "predict", *map(str, args)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip


def _one_line_error(proc, fragment):
    assert proc.returncode == 2, proc.stderr
    assert fragment in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@requires_shared
def test_real_drive_end_to_end(tmp_path):
    out = tmp_path / "out"
    espnet = MODELS / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"
    proc = _run(DRIVE23, "--depth-model", RTMONO, "--road-source", f"espnetv2:{espnet}", "--out", out)
    assert proc.returncode == 0, proc.stderr
    with open(out / "calibration.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["frame"] for r in rows] == [f"{i:010d}" for i in range(7)]
    for r in rows:
        assert r["ok"] == "True"
        assert 13.5 < float(r["scale"]) < 17.5  # the LiDAR's per-frame ratio is 15.2-16.3 here
        assert abs(float(r["pitch_deg"])) < 3 and abs(float(r["roll_deg"])) < 3
        # Metric depth at the image's own resolution; a 640x192 network frames by its training
        # focal length (auto), and at KITTI's own focal that is the whole image.
        metric = np.load(out / "depth" / f"{r['frame']}.npy")
        assert metric.shape == (375, 1242) and metric.dtype == np.float32
        assert np.isfinite(metric).all()
        png = np.asarray(Image.open(out / "depth" / f"{r['frame']}.png"))
        assert png.dtype == np.uint16
        np.testing.assert_allclose(png / 256.0, metric, atol=1 / 512 + 1e-6)
        assert np.asarray(Image.open(out / "road" / f"{r['frame']}.png")).any()
        assert np.asarray(Image.open(out / "vis" / f"{r['frame']}.png")).shape == (192, 640, 3)
    assert json.loads((out / "calibration.json").read_text())[0]["frame"] == "0000000000"
    assert "framing: focal (auto, for a 640-pixel-wide network" in proc.stdout
    # An existing output folder is not overwritten without --overwrite; --resume continues it.
    _one_line_error(_run(DRIVE23, "--depth-model", RTMONO, "--out", out), "--overwrite")
    lines = (out / "frames.jsonl").read_text().splitlines()
    (out / "frames.jsonl").write_text("\n".join(lines[:3]) + "\n")
    again = _run(DRIVE23, "--depth-model", RTMONO, "--road-source", f"espnetv2:{espnet}", "--out", out,
                 "--resume")  # fmt: skip
    assert again.returncode == 0
    with open(out / "calibration.csv") as f:
        assert [r["scale"] for r in csv.DictReader(f)] == [r["scale"] for r in rows]


@requires_shared
def test_object_frame_with_its_calibration_and_the_ground_detector(tmp_path):
    image = KITTI_OBJECT / "image_2" / "000001.png"
    proc = _run(image, "--depth-model", RTMONO, "--calib", KITTI_OBJECT / "calib" / "000001.txt",
                "--out", tmp_path / "o")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    row = json.loads((tmp_path / "o" / "calibration.json").read_text())[0]
    assert row["ok"] and row["num_points"] > 1000
    # The intervals use this network's floor, measured on real frames, and say so (its scale + shift
    # calibration's, the default for it); a floor given on the command line replaces it (and widens
    # the interval as asked).
    assert "floor 0.092, measured for RT-MonoDepth-S" in proc.stdout
    wide = _run(image, "--depth-model", RTMONO, "--calib", KITTI_OBJECT / "calib" / "000001.txt",
                "--out", tmp_path / "w", "--interval-floor", "0.2")  # fmt: skip
    assert wide.returncode == 0, wide.stderr
    assert "floor 0.092" not in wide.stdout
    row_wide = json.loads((tmp_path / "w" / "calibration.json").read_text())[0]
    assert row_wide["scale"] == row["scale"]
    width = np.log(row["scale_high"] / row["scale_low"])
    assert np.log(row_wide["scale_high"] / row_wide["scale_low"]) > 1.8 * width


@pytest.fixture
def tiny_model(tmp_path):
    encoder, decoder = build_depth_networks("rtmonodepth-s")
    save_depth_model(tmp_path / "model", DepthModel(encoder, decoder, 64, 192, "rtmonodepth-s"))
    return tmp_path / "model"


def test_bad_inputs(tmp_path, tiny_model):
    image = tmp_path / "frame.png"
    Image.fromarray(np.zeros((120, 360, 3), dtype=np.uint8)).save(image)
    cam = ["--intrinsics", "200,200,180,60"]
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "encoder.pth").write_bytes((tiny_model / "encoder.pth").read_bytes())
    _one_line_error(_run(image, "--depth-model", tmp_path / "broken", *cam, "--out", tmp_path / "a"),
                    "depth.pth: checkpoint file not found")  # fmt: skip
    fake = tmp_path / "fake.png"
    fake.write_text("not an image")
    _one_line_error(
        _run(fake, "--depth-model", tiny_model, *cam, "--out", tmp_path / "b"), "not a readable image"
    )
    calib = tmp_path / "calib.txt"
    calib.write_text("P0: 1 0 0 0 0 1 0 0 0 0 1 0\nR0_rect: 1 0 0 0 1 0 0 0 1\n")
    _one_line_error(_run(image, "--depth-model", tiny_model, "--calib", calib, "--out", tmp_path / "c"),
                    "has no camera 2")  # fmt: skip
    bad_height = ["--camera-height", "-1", "--out", tmp_path / "d"]
    _one_line_error(_run(image, "--depth-model", tiny_model, *cam, *bad_height),
                    "camera-height")  # fmt: skip
    assert not (tmp_path / "a").exists() and not (tmp_path / "d").exists()


def test_a_frame_without_road_is_a_row_not_a_crash(tmp_path, tiny_model):
    image = tmp_path / "sky.png"
    rows_of_sky = np.linspace(150, 230, 120, dtype=np.uint8)[:, None, None]  # a sky, not a blank frame
    Image.fromarray(np.broadcast_to(rows_of_sky, (120, 360, 3)).copy()).save(image)
    proc = _run(image, "--depth-model", tiny_model, "--intrinsics", "200,200,180,60", "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stderr
    row = json.loads((tmp_path / "o" / "calibration.json").read_text())[0]
    assert row["ok"] is False and row["reason"] not in ("", "blank_image")
    assert not (tmp_path / "o" / "depth" / "sky.npy").exists()


def test_a_folder_of_bmp_tiff_and_webp_frames_is_a_sequence(tmp_path, tiny_model):
    # Dashcam exports and frame grabbers write these too; each format holds the same pixels.
    rgb = np.random.default_rng(0).integers(0, 255, (120, 360, 3), dtype=np.uint8)
    folder = tmp_path / "frames"
    folder.mkdir()
    for k, suffix in enumerate((".bmp", ".tif", ".webp")):
        Image.fromarray(rgb).save(
            folder / f"f{k}{suffix}", **({"lossless": True} if suffix == ".webp" else {})
        )
    (folder / "notes.txt").write_text("not a frame")
    proc = _run(
        folder, "--depth-model", tiny_model, "--intrinsics", "200,200,180,60", "--out", tmp_path / "o"
    )
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert [r["frame"] for r in rows] == ["f0", "f1", "f2"]
    assert len({(r["ok"], r.get("scale")) for r in rows}) == 1  # the same pixels give the same row


def test_depth_model_shipped_names_the_packages_network(tmp_path):
    from roadscale.io.paths import files_sha256
    from roadscale.pretrained import shipped_model_folder

    image = tmp_path / "frame.png"
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (120, 360, 3), dtype=np.uint8)).save(image)
    args = (image, "--depth-model", "shipped", "--intrinsics", "200,200,180,60", "--out", tmp_path / "o")
    proc = _run(*args)
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    shipped = shipped_model_folder()
    expected = files_sha256([shipped / "encoder.pth", shipped / "depth.pth"])
    assert expected in json.dumps(manifest)
    assert _run(*args, "--resume").returncode == 0
    _one_line_error(_run(image, "--depth-model", "shiped", "--intrinsics", "200,200,180,60", "--out",
                         tmp_path / "p"), "or shipped, the package's own")  # fmt: skip
