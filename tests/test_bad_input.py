"""The bad-input corpus: every verb and the API, as a careful new user would get them wrong.

Each command-line case runs the real command line (``roadscale.cli.main``, in
this process for speed; ``test_run_folders.py`` runs real processes) and
asserts the exit code, one line on stderr naming the file or option, no
traceback, and that nothing in the workspace changed. Each API case asserts
the error class (``RoadscaleError``, also a ``ValueError``) and that its
message names the parameter.
"""

from __future__ import annotations

import hashlib
import json
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import KITTI_RAW, requires_shared
from helpers import assert_one_line_refusal
from PIL import Image, ImageDraw

from roadscale import RoadCalibrator
from roadscale.cli import main
from roadscale.errors import CheckpointError, InputError, RoadscaleError
from roadscale.networks import DepthModel, build_depth_networks, save_depth_model

#: KITTI-like intrinsics of the 120x360 test images.
CAM = ["--intrinsics", "200,200,180,60"]


def _png_header_only(path: Path, width: int, height: int) -> None:
    """A PNG whose header claims a size (no pixel data): what a decompression bomb looks like."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))


def _checkpoint(folder: Path, **encoder_overrides) -> Path:
    encoder, decoder = build_depth_networks("rtmonodepth-s")
    save_depth_model(folder, DepthModel(encoder, decoder, 64, 192, "rtmonodepth-s"))
    if encoder_overrides:
        state = torch.load(folder / "encoder.pth", weights_only=True)
        state.update(encoder_overrides)
        torch.save(state, folder / "encoder.pth")
    return folder


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A workspace of good and bad files; a case may only ever read it."""
    root = tmp_path_factory.mktemp("corpus")
    f = {}

    def put(name, writer):
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        writer(path)
        f[name.replace("/", "_").replace(".", "_")] = path
        return path

    rng = np.random.default_rng(0)
    from roadscale.synth import plane_scene

    scene = plane_scene(seed=0)
    f["K"] = scene.K
    put("depth.npy", lambda p: np.save(p, scene.depth / 20.0))
    put("mask.png", lambda p: Image.fromarray(scene.road_mask.astype(np.uint8) * 255).save(p))
    put("no_road.png", lambda p: Image.fromarray(np.zeros(scene.depth.shape, np.uint8)).save(p))
    put("small_mask.png", lambda p: Image.fromarray(np.zeros((10, 10), np.uint8)).save(p))
    put("empty.npy", lambda p: p.write_bytes(b""))
    put("garbage.npy", lambda p: p.write_text("this is not numpy"))
    put("structured.npy", lambda p: np.save(p, np.zeros((4, 4), dtype=[("a", "f4"), ("b", "i4")])))
    put("complex.npy", lambda p: np.save(p, np.zeros((8, 8), dtype=complex)))
    put("bool.npy", lambda p: np.save(p, np.ones((8, 8), dtype=bool)))
    put("object.npy", lambda p: np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True))
    put("vector.npy", lambda p: np.save(p, np.ones(10)))
    put("cube.npy", lambda p: np.save(p, np.ones((2, 3, 4))))
    put("one_pixel.npy", lambda p: np.save(p, np.ones((1, 1))))
    put("depth.txt", lambda p: p.write_text("1 2 3"))
    put("eight_bit.png", lambda p: Image.fromarray(np.zeros((20, 20), np.uint8)).save(p))
    put("corrupt.png", lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40))
    put("zero.png", lambda p: p.write_bytes(b""))
    put("text.png", lambda p: p.write_text("not an image"))
    put("bomb.png", lambda p: _png_header_only(p, 30000, 30000))
    put("tiny.png", lambda p: Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(p))
    image = rng.integers(0, 255, (120, 360, 3), dtype=np.uint8)
    put("images/a.png", lambda p: Image.fromarray(image).save(p))
    put("images/b.png", lambda p: Image.fromarray(image[:, ::-1]).save(p))
    # A PNG cut off half-way: its header reads, its pixels do not (found only when the frame is decoded).
    put("cut.png", lambda p: p.write_bytes((root / "images" / "a.png").read_bytes()[:20000]))
    (root / "dangling.png").symlink_to(root / "nowhere.png")
    (root / "empty_dir").mkdir()
    f["empty_dir"] = root / "empty_dir"
    put("a_file", lambda p: p.write_text("I am a file"))
    # calibration files
    put("calib5.txt", lambda p: p.write_text("P2: 1 2 3 4 5\n"))
    put("calib_zero_f.txt", lambda p: p.write_text("P2: 0 0 180 0 0 200 60 0 0 0 1 0\n"))
    put("calib_nan.txt", lambda p: p.write_text("P2: nan 0 180 0 0 200 60 0 0 0 1 0\n"))
    put("calib_bin.txt", lambda p: p.write_bytes(bytes(range(256)) * 4))
    put("calib_no_colon.txt", lambda p: p.write_text("P2 1 0 0\n"))
    put("calib_no_cam2.txt", lambda p: p.write_text("P0: 200 0 180 0 0 200 60 0 0 0 1 0\n"))
    # split files
    put("split_bin.txt", lambda p: p.write_bytes(b"\xff\xfe\x00\x01" * 50))
    put("split_bad_line.txt", lambda p: p.write_text("2011_09_26/x 12 l extra words\n"))
    put("split_empty.txt", lambda p: p.write_text("\n\n"))
    put("split_bad_side.txt", lambda p: p.write_text("2011_09_26/x 0000000000 q\n"))
    put("split_frame_text.txt", lambda p: p.write_text("2011_09_26/x abc l\n"))
    # checkpoints
    f["model"] = _checkpoint(root / "model")
    f["model_h0"] = _checkpoint(root / "model_h0", height=0)
    f["model_hneg"] = _checkpoint(root / "model_hneg", height=-64)
    f["model_htext"] = _checkpoint(root / "model_htext", height="tall")
    f["model_h100"] = _checkpoint(root / "model_h100", height=100)
    f["model_nowidth"] = _checkpoint(root / "model_nowidth")
    state = torch.load(root / "model_nowidth" / "encoder.pth", weights_only=True)
    state.pop("width")
    torch.save(state, root / "model_nowidth" / "encoder.pth")
    (root / "model_nodepth").mkdir()
    (root / "model_nodepth" / "encoder.pth").write_bytes((root / "model" / "encoder.pth").read_bytes())
    f["model_nodepth"] = root / "model_nodepth"
    (root / "model_corrupt").mkdir()
    (root / "model_corrupt" / "encoder.pth").write_bytes(b"garbage" * 100)
    (root / "model_corrupt" / "depth.pth").write_bytes((root / "model" / "depth.pth").read_bytes())
    f["model_corrupt"] = root / "model_corrupt"
    # a tiny synthetic KITTI raw layout with LiDAR for evaluate and export-gt
    from roadscale.synth import write_sequence

    write_sequence(root / "kitti", 7, 2, (64, 192), workers=1)
    f["kitti"] = root / "kitti"
    f["split"] = root / "kitti" / "splits" / "synth_0007.txt"
    put("preds3.npy", lambda p: np.save(p, np.ones((3, 64, 192), np.float32)))
    put("preds2.npy", lambda p: np.save(p, np.ones((2, 64, 192), np.float32)))
    put("preds_square.npy", lambda p: np.save(p, np.ones((2, 64, 64), np.float32)))
    put("preds_struct.npy", lambda p: np.save(p, np.zeros((2, 4, 4), dtype=[("a", "f4")])))
    put("gt_bad.npz", lambda p: np.savez(p, nothing=np.zeros(3)))
    # training configs
    put("cfg_list.json", lambda p: p.write_text("[1, 2]"))
    put("cfg_broken.json", lambda p: p.write_text("{not json"))
    for name, value in {
        "unknown": {"colour": 3},
        "height": {"height": 100},
        "batch": {"batch_size": 0},
        "arch": {"arch": "vgg"},
        "lr": {"learning_rate": -1},
        "seed": {"seed": -1},
        "bool": {"augment": "yes"},
        "text": {"num_epochs": "ten"},
    }.items():
        put(
            f"cfg_{name}.json",
            lambda p, v=value: p.write_text(json.dumps({"data_path": "x", "split": "y", **v})),
        )
    f["root"] = root
    return f


def _tree(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(root.rglob("*"))
    }


def _args(ws, template: list[str]) -> list[str]:
    out = []
    for item in template:
        if item.startswith("@"):
            key, _, rest = item[1:].partition("/")
            base = ws[key] if key in ws else ws["root"] / key
            out.append(str(base / rest) if rest else str(base))
        else:
            out.append(item)
    return out


# (id, argv with @name placeholders for workspace files, exit code, fragment of the one-line message)
CLI_CASES = [
    # the command line itself
    ("no-such-command", ["fly"], 2, "No such command"),
    ("unknown-option", ["calibrate", "--colour"], 2, "--colour"),
    ("int-option-text", ["calibrate", "--example", "--seed", "x"], 2, "--seed"),
    ("float-option-text", ["calibrate", "--example", "--camera-height", "tall"], 2, "--camera-height"),
    ("predict-missing-model", ["predict", "@images_a_png"], 2, "--depth-model"),
    ("evaluate-missing-split", ["evaluate", "--out", "@new_out"], 2, "--split"),
    ("synth-frames-text", ["synth", "-o", "@new_out", "--frames", "abc"], 2, "--frames"),
    ("demo-frames-float", ["demo", "--frames", "1.5", "-o", "@new_out"], 2, "--frames"),
    # calibrate: options
    ("cal-method", ["calibrate", "--example", "--method", "bogus"], 2, "--method"),
    ("cal-maxdist-neg", ["calibrate", "--example", "--max-distance", "-5"], 2, "--max-distance"),
    ("cal-maxdist-zero", ["calibrate", "--example", "--max-distance", "0"], 2, "--max-distance"),
    ("cal-maxdist-nan", ["calibrate", "--example", "--max-distance", "nan"], 2, "--max-distance"),
    ("cal-maxdist-inf", ["calibrate", "--example", "--max-distance", "inf"], 2, "--max-distance"),
    ("cal-lateral-neg", ["calibrate", "--example", "--max-lateral", "-1"], 2, "--max-lateral"),
    ("cal-height-zero", ["calibrate", "--example", "--camera-height", "0"], 2, "--camera-height"),
    ("calh-bad-motion", ["calibrate-height", "@images_a_png", "--speed", "@a_file", "--depth-model", "@model",
                         "--motion", "flow"], 2, "--motion"),
    ("calh-pnp-and-pose", ["calibrate-height", "@images_a_png", "--speed", "@a_file", "--depth-model", "@model",
                           "--motion", "pnp", "--pose-model", "@model"], 2, "--pose-model"),
    ("cal-height-neg", ["calibrate", "--example", "--camera-height", "-1.65"], 2, "--camera-height"),
    ("cal-height-nan", ["calibrate", "--example", "--camera-height", "nan"], 2, "--camera-height"),
    ("cal-height-huge", ["calibrate", "--example", "--camera-height", "1e9"], 2, "--camera-height"),
    ("cal-seed-neg", ["calibrate", "--example", "--seed", "-1"], 2, "--seed"),
    ("cal-nothing", ["calibrate"], 2, "--example"),
    ("cal-no-mask", ["calibrate", "@depth_npy", *CAM], 2, "--road-mask"),
    ("cal-no-K", ["calibrate", "@depth_npy", "--road-mask", "@mask_png"], 2, "--intrinsics"),
    ("cal-example-and-file", ["calibrate", "--example", "@depth_npy"], 2, "--example"),
    ("cal-K-three", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", "--intrinsics", "1,2,3"], 2,
     "--intrinsics"),
    ("cal-K-text", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", "--intrinsics", "a,b,c,d"], 2,
     "--intrinsics"),
    ("cal-K-zero-f", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", "--intrinsics", "0,7,3,9"], 2,
     "--intrinsics"),
    ("cal-K-neg-f", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", "--intrinsics", "-7,7,3,9"], 2,
     "--intrinsics"),
    ("cal-K-nan", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", "--intrinsics", "nan,7,3,9"], 2,
     "--intrinsics"),
    ("cal-Ksize-text", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "--intrinsics-size",
                        "abc"], 2, "--intrinsics-size"),
    ("cal-Ksize-zero", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "--intrinsics-size",
                        "0x640"], 2, "--intrinsics-size"),
    ("cal-Ksize-half", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "--intrinsics-size",
                        "192x"], 2, "--intrinsics-size"),
    # calibrate: the depth file
    ("cal-depth-missing", ["calibrate", "@nothing.npy", "--road-mask", "@mask_png", *CAM], 2, "nothing.npy"),
    ("cal-depth-empty", ["calibrate", "@empty_npy", "--road-mask", "@mask_png", *CAM], 2, "empty.npy"),
    ("cal-depth-garbage", ["calibrate", "@garbage_npy", "--road-mask", "@mask_png", *CAM], 2, "garbage.npy"),
    ("cal-depth-structured", ["calibrate", "@structured_npy", "--road-mask", "@mask_png", *CAM], 2,
     "structured.npy"),
    ("cal-depth-complex", ["calibrate", "@complex_npy", "--road-mask", "@mask_png", *CAM], 2, "complex.npy"),
    ("cal-depth-bool", ["calibrate", "@bool_npy", "--road-mask", "@mask_png", *CAM], 2, "bool.npy"),
    ("cal-depth-pickle", ["calibrate", "@object_npy", "--road-mask", "@mask_png", *CAM], 2, "object.npy"),
    ("cal-depth-1d", ["calibrate", "@vector_npy", "--road-mask", "@mask_png", *CAM], 2, "vector.npy"),
    ("cal-depth-3d", ["calibrate", "@cube_npy", "--road-mask", "@mask_png", *CAM], 2, "cube.npy"),
    ("cal-depth-1px", ["calibrate", "@one_pixel_npy", "--road-mask", "@mask_png", *CAM], 2, "one_pixel.npy"),
    ("cal-depth-txt", ["calibrate", "@depth_txt", "--road-mask", "@mask_png", *CAM], 2, "depth.txt"),
    ("cal-depth-8bit", ["calibrate", "@eight_bit_png", "--road-mask", "@mask_png", *CAM], 2, "eight_bit.png"),
    ("cal-depth-corrupt", ["calibrate", "@corrupt_png", "--road-mask", "@mask_png", *CAM], 2, "corrupt.png"),
    ("cal-depth-folder", ["calibrate", "@empty_dir", "--road-mask", "@mask_png", *CAM], 2, "empty_dir"),
    ("cal-depth-bomb", ["calibrate", "@bomb_png", "--road-mask", "@mask_png", *CAM], 2, "bomb.png"),
    # calibrate: the mask
    ("cal-mask-missing", ["calibrate", "@depth_npy", "--road-mask", "@none.png", *CAM], 2, "none.png"),
    ("cal-mask-corrupt", ["calibrate", "@depth_npy", "--road-mask", "@corrupt_png", *CAM], 2, "corrupt.png"),
    ("cal-mask-zero", ["calibrate", "@depth_npy", "--road-mask", "@zero_png", *CAM], 2, "zero.png"),
    ("cal-mask-text", ["calibrate", "@depth_npy", "--road-mask", "@text_png", *CAM], 2, "text.png"),
    ("cal-mask-size", ["calibrate", "@depth_npy", "--road-mask", "@small_mask_png", *CAM], 2,
     "small_mask.png"),
    ("cal-mask-bomb", ["calibrate", "@depth_npy", "--road-mask", "@bomb_png", *CAM], 2, "bomb.png"),
    ("cal-mask-folder", ["calibrate", "@depth_npy", "--road-mask", "@empty_dir", *CAM], 2, "empty_dir"),
    # calibrate: outputs
    ("cal-out-folder", ["calibrate", "--example", "-o", "@empty_dir"], 2, "--output"),
    ("cal-out-is-input", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "-o", "@depth_npy"], 2,
     "is also an input"),
    ("cal-out-is-mask", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "--json", "@mask_png"], 2,
     "--json"),
    ("cal-out-suffix", ["calibrate", "--example", "-o", "@out.txt"], 2, "--output"),
    ("cal-out-under-file", ["calibrate", "--example", "-o", "@a_file/x.npy"], 2, "a_file"),
    ("cal-out-unwritable", ["calibrate", "--example", "-o", "/proc/roadscale-test/x.npy"], 2, "--output"),
    ("cal-json-folder", ["calibrate", "--example", "--json", "@empty_dir"], 2, "--json"),
    ("cal-json-under-file", ["calibrate", "--example", "--json", "@a_file/c.json"], 2, "--json"),
    ("cal-json-suffix", ["calibrate", "--example", "--json", "@c.npy"], 2, "--json"),
    ("cal-json-unwritable", ["calibrate", "--example", "--json", "/sys/roadscale.json"], 2, "--json"),
    ("cal-json-is-depth", ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *CAM, "--json", "@depth_npy"],
     2, "--json"),
    ("cal-no-scale", ["calibrate", "@depth_npy", "--road-mask", "@no_road_png", *CAM, "-o", "@m.npy", "--json",
                      "@m.json"], 1, "no scale"),
    ("cal-no-scale-json-only", ["calibrate", "@depth_npy", "--road-mask", "@no_road_png", *CAM, "--json",
                                "@m.json"], 1, "too_few_points"),
    # predict: inputs
    ("pred-input-missing", ["predict", "@nothing.png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "nothing.png"),
    ("pred-glob-nothing", ["predict", "@images/*.jpg", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "matches no image"),
    ("pred-empty-folder", ["predict", "@empty_dir", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "empty_dir"),
    ("pred-corrupt-image", ["predict", "@corrupt_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "corrupt.png"),
    ("pred-zero-image", ["predict", "@zero_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "zero.png"),
    ("pred-text-image", ["predict", "@text_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "text.png"),
    ("pred-bomb-image", ["predict", "@bomb_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "bomb.png"),
    ("pred-tiny-image", ["predict", "@tiny_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "tiny.png"),
    ("pred-cut-off-image", ["predict", "@cut_png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "cut.png: not a readable image"),
    ("pred-dangling-link", ["predict", "@dangling.png", "--depth-model", "@model", *CAM, "-o", "@new_out"], 2,
     "a link to"),
    ("pred-one-bad-of-two", ["predict", "@images_a_png", "@text_png", "--depth-model", "@model", *CAM, "-o",
                             "@new_out"], 2, "text.png"),
    # predict: the depth model
    ("pred-model-missing", ["predict", "@images_a_png", "--depth-model", "@nomodel", *CAM, "-o", "@new_out"], 2,
     "--depth-model"),
    ("pred-model-is-file", ["predict", "@images_a_png", "--depth-model", "@a_file", *CAM, "-o", "@new_out"], 2,
     "--depth-model"),
    ("pred-model-no-depth", ["predict", "@images_a_png", "--depth-model", "@model_nodepth", *CAM, "-o",
                             "@new_out"], 2, "depth.pth"),
    ("pred-model-corrupt", ["predict", "@images_a_png", "--depth-model", "@model_corrupt", *CAM, "-o",
                            "@new_out"], 2, "encoder.pth"),
    ("pred-model-h0", ["predict", "@images_a_png", "--depth-model", "@model_h0", *CAM, "-o", "@new_out"], 2,
     "'height'"),
    ("pred-model-hneg", ["predict", "@images_a_png", "--depth-model", "@model_hneg", *CAM, "-o", "@new_out"], 2,
     "'height'"),
    ("pred-model-htext", ["predict", "@images_a_png", "--depth-model", "@model_htext", *CAM, "-o", "@new_out"],
     2, "'height'"),
    ("pred-model-h100", ["predict", "@images_a_png", "--depth-model", "@model_h100", *CAM, "-o", "@new_out"],
     2, "multiple of 16"),
    ("pred-model-nowidth", ["predict", "@images_a_png", "--depth-model", "@model_nowidth", *CAM, "-o",
                            "@new_out"], 2, "'width'"),
    ("pred-arch-wrong", ["predict", "@images_a_png", "--depth-model", "@model", "--arch", "resnet18", *CAM, "-o",
                         "@new_out"], 2, "resnet18"),
    # predict: the road source
    ("pred-road-bogus", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source", "sky",
                         "-o", "@new_out"], 2, "--road-source"),
    ("pred-road-lidar", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source", "lidar",
                         "-o", "@new_out"], 2, "--road-source"),
    ("pred-road-missing", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source",
                           "espnetv2:/nowhere/w.pth", "-o", "@new_out"], 2, "w.pth"),
    ("pred-road-nopath", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source",
                          "espnetv2:", "-o", "@new_out"], 2, "--road-source"),
    ("pred-road-size", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source",
                        "espnetv2:@a_file@big", "-o", "@new_out"], 2, "'@'"),
    ("pred-road-kind", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--road-source",
                        "yolo:@a_file", "-o", "@new_out"], 2, "--road-source"),
    # predict: the camera
    ("pred-no-camera", ["predict", "@images_a_png", "--depth-model", "@model", "-o", "@new_out"], 2, "--calib"),
    ("pred-calib-and-K", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--calib",
                          "@calib5_txt", "-o", "@new_out"], 2, "--calib"),
    ("pred-calib-missing", ["predict", "@images_a_png", "--depth-model", "@model", "--calib", "@nocalib.txt",
                            "-o", "@new_out"], 2, "nocalib.txt"),
    ("pred-calib-5", ["predict", "@images_a_png", "--depth-model", "@model", "--calib", "@calib5_txt", "-o",
                      "@new_out"], 2, "calib5.txt"),
    ("pred-calib-zero-f", ["predict", "@images_a_png", "--depth-model", "@model", "--calib",
                           "@calib_zero_f_txt", "-o", "@new_out"], 2, "focal"),
    ("pred-calib-nan", ["predict", "@images_a_png", "--depth-model", "@model", "--calib", "@calib_nan_txt",
                        "-o", "@new_out"], 2, "calib_nan.txt"),
    ("pred-calib-binary", ["predict", "@images_a_png", "--depth-model", "@model", "--calib", "@calib_bin_txt",
                           "-o", "@new_out"], 2, "calib_bin.txt"),
    ("pred-calib-colon", ["predict", "@images_a_png", "--depth-model", "@model", "--calib",
                          "@calib_no_colon_txt", "-o", "@new_out"], 2, "calib_no_colon.txt"),
    ("pred-calib-no-cam", ["predict", "@images_a_png", "--depth-model", "@model", "--calib",
                           "@calib_no_cam2_txt", "-o", "@new_out"], 2, "no camera 2"),
    ("pred-K-bad", ["predict", "@images_a_png", "--depth-model", "@model", "--intrinsics", "1,2", "-o",
                    "@new_out"], 2, "--intrinsics"),
    # predict: options
    ("pred-batch-0", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--batch-size", "0", "-o",
                      "@new_out"], 2, "--batch-size"),
    ("pred-device", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--device", "tpu", "-o",
                     "@new_out"], 2, "--device"),
    ("pred-cam-7", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--cam", "7", "-o",
                    "@new_out"], 2, "--cam"),
    ("pred-height", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--camera-height", "-1", "-o",
                     "@new_out"], 2, "--camera-height"),
    ("pred-framing", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--framing", "zoom", "-o", "@new_out"], 2, "--framing"),
    ("pred-output-grid", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--output-grid", "half", "-o", "@new_out"], 2, "--output-grid"),
    ("pred-every-0", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--every", "0", "-o", "@new_out"], 2, "--every"),
    ("pred-end-before-start", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--start", "5", "--end", "2", "-o", "@new_out"], 2, "--end"),
    ("pred-backend", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--backend", "tensorrt", "-o", "@new_out"], 2, "--backend"),
    ("pred-pitch", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--pitch", "60", "-o", "@new_out"], 2, "--pitch"),
    ("pred-video-out-suffix", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--video-out", "@depth.avi", "-o", "@new_out"], 2, "--video-out"),
    ("pred-video-out-ray", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--video-out", "@depth.mp4", "--ray", "local", "-o", "@new_out"], 2, "--ray"),
    ("pred-camera-missing", ["predict", "@images_a_png", "--depth-model", "@model", "--camera", "@nocam.yaml",
                             "-o", "@new_out"], 2, "nocam.yaml"),
    ("pred-camera-and-K", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "--camera", "@a_file", "-o", "@new_out"], 2, "--camera"),
    ("pred-release-unknown", ["predict", "@images_a_png", "--depth-model", "mono_9000x1", *CAM, "-o",
                              "@new_out"], 2, "not an official release"),
    # predict: the output folder
    ("pred-out-file", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o", "@a_file"], 2,
     "is a file"),
    ("pred-out-under-file", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o",
                             "@a_file/out"], 2, "a_file"),
    ("pred-out-unwritable", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o",
                             "/proc/roadscale-out"], 2, "--out"),
    ("pred-out-not-empty", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o", "@kitti"], 2,
     "--overwrite"),
    ("pred-out-holds-input", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o", "@images"], 2,
     "holds one (a.png)"),
    ("pred-both-flags", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o", "@images",
                         "--overwrite", "--resume"], 2, "--overwrite"),
    ("pred-resume-foreign", ["predict", "@images_a_png", "--depth-model", "@model", *CAM, "-o", "@kitti",
                             "--resume"], 2, "manifest.json"),
    # evaluate
    ("ev-on-failure", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                       "--pred-kind", "depth", "--on-failure", "bogus", "-o", "@new_out"], 2, "--on-failure"),
    ("ev-gt-kind", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                    "--pred-kind", "depth", "--gt-kind", "radar", "-o", "@new_out"], 2, "--gt-kind"),
    ("ev-pred-kind", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                      "--pred-kind", "heat", "-o", "@new_out"], 2, "--pred-kind"),
    ("ev-no-pred-kind", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                         "@preds3_npy", "-o", "@new_out"], 2, "--pred-kind"),
    ("ev-maxdist", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                    "--pred-kind", "depth", "--max-distance", "-5", "-o", "@new_out"], 2, "--max-distance"),
    ("ev-seed", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                 "--pred-kind", "depth", "--seed", "-3", "-o", "@new_out"], 2, "--seed"),
    ("ev-train-scale-0", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                          "@preds3_npy", "--pred-kind", "depth", "--train-scale", "0", "-o", "@new_out"], 2,
     "--train-scale"),
    ("ev-road-class", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                       "--pred-kind", "depth", "--road-class", "-1", "-o", "@new_out"], 2, "--road-class"),
    ("ev-height", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                   "--pred-kind", "depth", "--camera-height", "0", "-o", "@new_out"], 2, "--camera-height"),
    ("ev-none", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "-o", "@new_out"], 2,
     "--predictions"),
    ("ev-both", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                 "--pred-kind", "depth", "--depth-model", "@model", "-o", "@new_out"], 2, "--predictions"),
    ("ev-model-missing", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--depth-model", "@nomodel",
                          "-o", "@new_out"], 2, "--depth-model"),
    ("ev-pred-count", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                       "--pred-kind", "depth", "-o", "@new_out"], 2, "3 predictions"),
    ("ev-pred-aspect", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds_square_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "aspect"),
    ("ev-pred-missing", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                         "@nopreds.npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "nopreds.npy"),
    ("ev-pred-txt", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@depth_txt",
                     "--pred-kind", "depth", "-o", "@new_out"], 2, "depth.txt"),
    ("ev-pred-garbage", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                         "@garbage_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "garbage.npy"),
    ("ev-pred-empty", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@empty_npy",
                       "--pred-kind", "depth", "-o", "@new_out"], 2, "empty.npy"),
    ("ev-pred-struct", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                        "@preds_struct_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "preds_struct.npy"),
    ("ev-split-missing", ["evaluate", "--split", "@nosplit.txt", "--kitti-root", "@kitti", "--predictions",
                          "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "nosplit.txt"),
    ("ev-split-binary", ["evaluate", "--split", "@split_bin_txt", "--kitti-root", "@kitti", "--predictions",
                         "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "split_bin.txt"),
    ("ev-split-line", ["evaluate", "--split", "@split_bad_line_txt", "--kitti-root", "@kitti", "--predictions",
                       "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "split_bad_line.txt:1"),
    ("ev-split-empty", ["evaluate", "--split", "@split_empty_txt", "--kitti-root", "@kitti", "--predictions",
                        "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "no entries"),
    ("ev-split-side", ["evaluate", "--split", "@split_bad_side_txt", "--kitti-root", "@kitti", "--predictions",
                       "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "side"),
    ("ev-split-frame", ["evaluate", "--split", "@split_frame_text_txt", "--kitti-root", "@kitti",
                        "--predictions", "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2,
     "split_frame_text.txt:1"),
    ("ev-split-is-folder", ["evaluate", "--split", "@empty_dir", "--kitti-root", "@kitti", "--predictions",
                            "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "empty_dir"),
    ("ev-masks-and-road", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                           "@preds3_npy", "--pred-kind", "depth", "--road-masks", "@empty_dir", "--road-source",
                           "ground", "-o", "@new_out"], 2, "--road-masks"),
    ("ev-road-bogus", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                       "--pred-kind", "depth", "--road-source", "sky", "-o", "@new_out"], 2, "--road-source"),
    ("ev-masks-missing", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                          "@preds2_npy", "--pred-kind", "depth", "--road-masks", "@nomasks", "-o", "@new_out"], 2,
     "nomasks"),
    ("ev-out-file", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds3_npy",
                     "--pred-kind", "depth", "-o", "@a_file"], 2, "is a file"),
    ("ev-out-under-file", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                           "@preds3_npy", "--pred-kind", "depth", "-o", "@a_file/rep"], 2, "a_file"),
    ("ev-out-unwritable", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                           "@preds3_npy", "--pred-kind", "depth", "-o", "/proc/roadscale-ev"], 2, "--out"),
    ("ev-root-missing", ["evaluate", "--split", "@split", "--kitti-root", "@nokitti", "--predictions",
                         "@preds3_npy", "--pred-kind", "depth", "-o", "@new_out"], 2, "nokitti"),
    ("ev-no-root", ["evaluate", "--split", "@split", "--predictions", "@preds3_npy", "--pred-kind", "depth",
                    "-o", "@new_out"], 2, "KITTI"),
    ("ev-gt-missing", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds2_npy",
                       "--pred-kind", "depth", "--gt-file", "@nogt.npz", "-o", "@new_out"], 2, "nogt.npz"),
    ("ev-gt-bad", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions", "@preds2_npy",
                   "--pred-kind", "depth", "--gt-file", "@gt_bad_npz", "-o", "@new_out"], 2, "gt_bad.npz"),
    ("ev-train-split", ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--predictions",
                        "@preds3_npy", "--pred-kind", "depth", "--train-split", "@split", "-o", "@new_out"], 2,
     "--train-split"),
    # export-gt
    ("gt-out-folder", ["export-gt", "--split", "@split", "--kitti-root", "@kitti", "-o", "@empty_dir"], 2,
     "is a folder"),
    ("gt-out-suffix", ["export-gt", "--split", "@split", "--kitti-root", "@kitti", "-o", "@gt.txt"], 2, ".npz"),
    ("gt-out-under-file", ["export-gt", "--split", "@split", "--kitti-root", "@kitti", "-o", "@a_file/g.npz"],
     2, "a_file"),
    ("gt-split-missing", ["export-gt", "--split", "@nosplit.txt", "--kitti-root", "@kitti", "-o", "@g.npz"], 2,
     "nosplit.txt"),
    ("gt-kind", ["export-gt", "--split", "@split", "--kitti-root", "@kitti", "--gt-kind", "x", "-o", "@g.npz"],
     2, "--gt-kind"),
    ("gt-root-missing", ["export-gt", "--split", "@split", "--kitti-root", "@nokitti", "-o", "@g.npz"], 2,
     "nokitti"),
    # demo
    ("demo-seed-neg", ["demo", "--seed", "-1", "-o", "@new_out"], 2, "--seed"),
    ("demo-frames-0", ["demo", "--frames", "0", "-o", "@new_out"], 2, "--frames"),
    ("demo-frames-neg", ["demo", "--frames", "-3", "-o", "@new_out"], 2, "--frames"),
    ("demo-workers-neg", ["demo", "--workers", "-1", "-o", "@new_out"], 2, "--workers"),
    ("demo-size-text", ["demo", "--size", "big", "-o", "@new_out"], 2, "--size"),
    ("demo-size-zero", ["demo", "--size", "0x10", "-o", "@new_out"], 2, "--size"),
    ("demo-out-file", ["demo", "-o", "@a_file"], 2, "is a file"),
    ("demo-out-unwritable", ["demo", "-o", "/proc/roadscale-demo"], 2, "--out"),
    ("demo-height", ["demo", "--camera-height", "0", "-o", "@new_out"], 2, "--camera-height"),
    ("demo-root-missing", ["demo", "--kitti-root", "@nokitti", "-o", "@new_out"], 2, "nokitti"),
    ("demo-split-no-root", ["demo", "--split", "@split", "-o", "@new_out"], 2, "--kitti-root"),
    ("demo-seed-with-root", ["demo", "--kitti-root", "@kitti", "--seed", "3", "-o", "@new_out"], 2, "--seed"),
    ("demo-road-model", ["demo", "--kitti-root", "@kitti", "--road-model", "x:y", "-o", "@new_out"], 2,
     "--road-model"),
    ("demo-model-missing", ["demo", "--depth-model", "@nomodel", "-o", "@new_out"], 2, "--depth-model"),
    ("demo-model-corrupt", ["demo", "--depth-model", "@model_corrupt", "-o", "@new_out"], 2, "encoder.pth"),
    # synth
    ("synth-seeds-text", ["synth", "-o", "@new_out", "--seeds", "a-b"], 2, "--seeds"),
    ("synth-seeds-neg", ["synth", "-o", "@new_out", "--seeds", "-1"], 2, "--seeds"),
    ("synth-seeds-3", ["synth", "-o", "@new_out", "--seeds", "0-1-2"], 2, "--seeds"),
    ("synth-seeds-huge", ["synth", "-o", "@new_out", "--seeds", "99999999999999999999"], 2, "--seeds"),
    ("synth-seeds-reversed", ["synth", "-o", "@new_out", "--seeds", "5-2"], 2, "reversed"),
    ("synth-seeds-empty", ["synth", "-o", "@new_out", "--seeds", ""], 2, "--seeds"),
    ("synth-seeds-hole", ["synth", "-o", "@new_out", "--seeds", "1,,2"], 2, "--seeds"),
    ("synth-seeds-twice", ["synth", "-o", "@new_out", "--seeds", "1,1"], 2, "twice"),
    ("synth-seeds-many", ["synth", "-o", "@new_out", "--seeds", "0-99999"], 2, "--seeds"),
    ("synth-workers", ["synth", "-o", "@new_out", "--workers", "-1"], 2, "--workers"),
    ("synth-frames-0", ["synth", "-o", "@new_out", "--frames", "0"], 2, "--frames"),
    ("synth-speed", ["synth", "-o", "@new_out", "--speed", "0"], 2, "--speed"),
    ("synth-size", ["synth", "-o", "@new_out", "--size", "10"], 2, "--size"),
    ("synth-height", ["synth", "-o", "@new_out", "--camera-height", "nan"], 2, "--camera-height"),
    ("synth-out-file", ["synth", "-o", "@a_file"], 2, "is a file"),
    # train
    ("train-config-missing", ["train", "--config", "@nocfg.json"], 2, "nocfg.json"),
    ("train-config-list", ["train", "--config", "@cfg_list_json"], 2, "cfg_list.json"),
    ("train-config-broken", ["train", "--config", "@cfg_broken_json"], 2, "cfg_broken.json"),
    ("train-config-unknown", ["train", "--config", "@cfg_unknown_json"], 2, "colour"),
    ("train-config-height", ["train", "--config", "@cfg_height_json"], 2, "multiples of 32"),
    ("train-config-batch", ["train", "--config", "@cfg_batch_json"], 2, "batch_size"),
    ("train-config-arch", ["train", "--config", "@cfg_arch_json"], 2, "arch"),
    ("train-config-lr", ["train", "--config", "@cfg_lr_json"], 2, "learning_rate"),
    ("train-config-seed", ["train", "--config", "@cfg_seed_json"], 2, "seed"),
    ("train-config-bool", ["train", "--config", "@cfg_bool_json"], 2, "augment"),
    ("train-config-text", ["train", "--config", "@cfg_text_json"], 2, "num_epochs"),
    ("train-no-data", ["train", "--out", "@new_out"], 2, "--data-path"),
    ("train-batch-flag", ["train", "--data-path", "@kitti", "--split", "@split", "--batch-size", "0"], 2,
     "batch_size"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "code", "fragment"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES]
)
def test_command_line_bad_input(ws, capfd, argv, code, fragment):
    before = _tree(ws["root"])
    assert main(_args(ws, argv)) == code
    assert_one_line_refusal(capfd.readouterr(), fragment)
    assert _tree(ws["root"]) == before, "a refused command changed the workspace"


def test_the_corpus_is_large_and_its_ids_unique():
    ids = [c[0] for c in CLI_CASES] + [c[0] for c in API_CASES]
    assert len(ids) == len(set(ids))
    assert len(ids) >= 150


def test_an_internal_error_is_one_line_and_debug_shows_the_traceback(ws, capfd, monkeypatch):
    calibrate_cli = sys.modules["roadscale.cli.calibrate"]

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(calibrate_cli, "plane_scene", broken)
    assert main(["calibrate", "--example"]) == 3
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "internal error (ZeroDivisionError: boom)" in err and "--debug" in err
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "calibrate", "--example"])


def test_messages_print_verbatim(ws, capfd):
    # Text in square brackets (an extra's name, a list) must not be eaten as console markup.
    assert main(["predict", "@x", "--depth-model", "[openvino]", *CAM, "-o", str(ws["root"] / "n")]) == 2
    assert "[openvino]" in capfd.readouterr().err


def test_a_failed_calibration_with_outputs_writes_nothing(ws, tmp_path):
    K = ws["K"]
    cam = ["--intrinsics", f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}"]
    argv = _args(ws, ["calibrate", "@depth_npy", "--road-mask", "@no_road_png", *cam])
    assert main([*argv, "-o", str(tmp_path / "m.npy"), "--json", str(tmp_path / "c.json")]) == 1
    assert list(tmp_path.iterdir()) == []
    assert main([*_args(ws, ["calibrate", "@depth_npy", "--road-mask", "@mask_png", *cam]),
                 "-o", str(tmp_path / "m.npy"), "--json", str(tmp_path / "c.json")]) == 0  # fmt: skip
    assert json.loads((tmp_path / "c.json").read_text())["ok"] is True
    assert np.load(tmp_path / "m.npy").shape == np.load(ws["depth_npy"]).shape


# (id, callable(ws), error class, fragment of the message)
def _calibrate(depth=None, mask=None, K=None, **kw):
    def call(ws):
        d = np.load(ws["depth_npy"]) if depth is None else depth
        m = np.asarray(Image.open(ws["mask_png"])) > 0 if mask is None else mask
        return RoadCalibrator(**kw).calibrate(d, m, ws["K"] if K is None else K)

    return call


def _ctor(cls_path: str, **kw):
    def call(ws):
        module, name = cls_path.rsplit(".", 1)
        import importlib

        return getattr(importlib.import_module(module), name)(**kw)

    return call


def _fn(path: str, *args):
    def call(ws):
        import importlib

        module, name = path.rsplit(".", 1)
        real = [ws[a[1:]] if isinstance(a, str) and a.startswith("@") else a for a in args]
        return getattr(importlib.import_module(module), name)(*real)

    return call


API_CASES = [
    ("api-height-bool", _ctor("roadscale.RoadCalibrator", camera_height=True), InputError, "camera_height"),
    ("api-height-text", _ctor("roadscale.RoadCalibrator", camera_height="1.65"), InputError, "camera_height"),
    ("api-height-nan", _ctor("roadscale.RoadCalibrator", camera_height=float("nan")), InputError,
     "camera_height"),
    ("api-height-neg", _ctor("roadscale.RoadCalibrator", camera_height=-1), InputError, "camera_height"),
    ("api-min-points", _ctor("roadscale.RoadCalibrator", min_points=2.5), InputError, "min_points"),
    ("api-tilt", _ctor("roadscale.RoadCalibrator", max_tilt_deg=0), InputError, "max_tilt_deg"),
    ("api-inlier", _ctor("roadscale.RoadCalibrator", min_inlier_ratio=1.5), InputError, "min_inlier_ratio"),
    ("api-hypotheses", _ctor("roadscale.RoadCalibrator", num_hypotheses=0), InputError, "num_hypotheses"),
    ("api-seed", _ctor("roadscale.RoadCalibrator", seed=-1), InputError, "seed"),
    ("api-method", _ctor("roadscale.RoadCalibrator", method="hough"), InputError, "method"),
    ("api-flat-ratio", _ctor("roadscale.RoadCalibrator", max_flat_ratio=0.5), InputError, "max_flat_ratio"),
    ("api-shape", _calibrate(mask=np.ones((3, 3), bool)), InputError, "road_mask shape"),
    ("api-empty", _calibrate(depth=np.zeros((0, 0)), mask=np.zeros((0, 0), bool)), InputError, "empty"),
    ("api-1d", _calibrate(depth=np.ones(10), mask=np.ones(10, bool)), InputError, "(H, W)"),
    ("api-K-nan", _calibrate(K=np.full((3, 3), np.nan)), InputError, "K"),
    ("api-K-shape", _calibrate(K=np.eye(2)), InputError, "K"),
    ("api-K-normalised", _calibrate(K=np.array([[0.58, 0, 0.5], [0, 1.92, 0.5], [0, 0, 1]])), InputError,
     "normalised K"),
    ("api-mask-float", _calibrate(mask=np.full((192, 640), 0.5)), InputError, "road_mask"),
    ("api-ground-stencil", _ctor("roadscale.ground.GroundDetector", stencil=0), InputError, "stencil"),
    ("api-ground-angle", _ctor("roadscale.ground.GroundDetector", max_angle_deg=-1), InputError,
     "max_angle_deg"),
    ("api-ground-height", _ctor("roadscale.ground.GroundDetector", camera_height="x"), InputError,
     "camera_height"),
    ("api-fit-method", _fn("roadscale.fit_plane", np.ones((10, 3)), "hough"), InputError, "method"),
    ("api-fit-nan", _fn("roadscale.fit_plane", np.full((10, 3), np.nan)), InputError, "non-finite"),
    ("api-depth-kind", _fn("roadscale.io.read_depth_file", "@depth_npy", "height"), InputError, "depth"),
    ("api-depth-empty", _fn("roadscale.io.read_depth_file", "@empty_npy", "depth"), InputError, "empty.npy"),
    ("api-mask-bomb", _fn("roadscale.io.read_mask_png", "@bomb_png"), InputError, "bomb.png"),
    ("api-mask-class-rgb", _fn("roadscale.io.read_mask_png", "@images_a_png", 0), InputError, "one channel"),
    ("api-rgb-tiny", _fn("roadscale.io.read_rgb", "@tiny_png"), InputError, "tiny.png"),
    ("api-split-bin", _fn("roadscale.kitti.read_split_file", "@split_bin_txt"), InputError, "split_bin.txt"),
    ("api-calib-5", _fn("roadscale.kitti.camera.read_camera_intrinsics", "@calib5_txt"), InputError, "P2"),
    ("api-model-h0", _fn("roadscale.networks.load_depth_model", "@model_h0"), CheckpointError, "height"),
    ("api-model-corrupt", _fn("roadscale.networks.load_depth_model", "@model_corrupt"), CheckpointError,
     "encoder.pth"),
    ("api-road-spec", _fn("roadscale.road_spec.parse_road_spec", "segformer"), InputError, "--road-source"),
    ("api-rescale", _fn("roadscale.geometry.rescale_intrinsics", np.eye(3), (0, 10), (5, 5)), InputError,
     "size"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("call", "error", "fragment"), [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES]
)
def test_api_bad_input(ws, call, error, fragment):
    with pytest.raises(error) as info:
        call(ws)
    assert isinstance(info.value, RoadscaleError) and isinstance(info.value, ValueError)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_numpy_numbers_are_numbers(ws):
    cal = RoadCalibrator(camera_height=np.float32(1.65), min_points=np.int64(100), seed=np.uint8(3))
    assert isinstance(cal.camera_height, float) and isinstance(cal.min_points, int)
    result = _calibrate(camera_height=np.float64(1.65))(ws)
    assert result.ok


@pytest.mark.parametrize("unit", [1e-30, 1e-10, 1e-3, 1.0, 1e3, 1e10, 1e20, 1e40])
def test_the_scale_does_not_depend_on_the_depth_unit(ws, unit):
    depth = np.load(ws["depth_npy"])
    mask = np.asarray(Image.open(ws["mask_png"])) > 0
    reference = RoadCalibrator().calibrate(depth, mask, ws["K"])
    cal = RoadCalibrator().calibrate(depth * unit, mask, ws["K"])
    assert cal.ok and reference.ok
    np.testing.assert_allclose(cal.scale * unit, reference.scale, rtol=1e-9)
    np.testing.assert_allclose(cal.pitch_deg, reference.pitch_deg, atol=1e-9)


@requires_shared
def test_a_blank_frame_gets_no_scale_and_a_real_one_does():
    """A covered lens or a dead sensor: the depth network still draws its prior, a road-like ramp,
    which the segmentation-free ground detector would fit a plane to; the frame is refused."""
    from roadscale.camera import read_camera_file
    from roadscale.io import read_rgb
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import road_source_from_spec

    drive = KITTI_RAW / "2011_09_26"
    frame = read_rgb(drive / "2011_09_26_drive_0060_sync" / "image_02" / "data" / "0000000010.png")
    camera = read_camera_file(drive / "calib_cam_to_cam.txt")
    pipeline = MetricDepthPipeline(
        load_shipped_depth_model(), road_source_from_spec("ground"), camera, "crop"
    )
    noise = np.random.default_rng(0).normal(0, 1.0, frame.shape)  # a sensor's noise floor, no scene
    overlay = Image.fromarray(np.zeros_like(frame))  # a dashcam's burnt-in date and speed on black
    draw = ImageDraw.Draw(overlay)
    draw.text((20, frame.shape[0] - 30), "2026/12/17 03:04:05  52 km/h", fill=(255, 255, 255))
    draw.rectangle((frame.shape[1] - 140, 10, frame.shape[1] - 10, 40), fill=(255, 255, 255))
    # A covered lens at night with the gain turned up: all noise, no scene (the ground detector
    # gave it a confident scale before).
    gain = np.random.default_rng(1).normal(90, 35, frame.shape)
    blank = [np.zeros_like(frame), np.full_like(frame, 255), np.clip(20 + noise, 0, 255).astype(np.uint8),
             np.asarray(overlay), np.clip(gain, 0, 255).astype(np.uint8),
             np.random.default_rng(2).integers(0, 256, frame.shape, dtype=np.uint8)]  # fmt: skip
    # A dark frame still shows the scene, with its sensor's noise too.
    dim = np.clip(frame * 0.1 + np.random.default_rng(3).normal(0, 6, frame.shape), 0, 255).astype(np.uint8)
    results = pipeline.run([frame, *blank, dim])
    assert results[0].calibration.ok
    assert [r.calibration.reason for r in results[1:7]] == ["blank_image"] * 6
    assert all(not r.calibration.ok and r.metric_depth is None for r in results[1:7])
    assert results[7].calibration.reason != "blank_image"


def test_evaluate_and_export_take_the_shipped_network_by_name(ws, tmp_path):
    """Every verb with --depth-model reads a folder, a release name or ``shipped`` alike."""
    from roadscale.pretrained import shipped_model_folder

    out = tmp_path / "eval"
    argv = ["evaluate", "--split", "@split", "--kitti-root", "@kitti", "--depth-model", "shipped",
            "--road-source", "ground", "--out", str(out)]  # fmt: skip
    assert main(_args(ws, argv)) == 0
    gt_median = json.loads((out / "results.json").read_text())["table1"]["gt_median"]
    assert gt_median["frames_used"] == gt_median["frames_total"] > 0
    assert 0.0 < gt_median["abs_rel"] < 0.5  # the shipped network's depth of the workspace's drive
    onnx = tmp_path / "shipped.onnx"
    assert main(["export-onnx", "--depth-model", "shipped", "--out", str(onnx)]) == 0
    assert onnx.stat().st_size > 1_000_000  # the shipped weights (2.5 MB in float16, float32 here)
    assert (shipped_model_folder() / "encoder.pth").is_file()
