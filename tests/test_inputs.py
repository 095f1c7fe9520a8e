"""Prediction, mask and ground-truth files for `evaluate`; the failure policies."""

import math

import numpy as np
import pytest
from conftest import KITTI_RAW, requires_shared
from PIL import Image

from roadscale.evaluation import GroundTruthFile, PredictionSource, export_ground_truth
from roadscale.evaluation.runner import _apply_policy
from roadscale.io import InputError, read_depth_file, write_depth_png16
from roadscale.kitti import KittiFrames, SplitEntry


def test_kitti_png_depth_round_trip(tmp_path):
    depth = np.array([[0.0, 1.0, 12.3456], [80.0, 255.0, np.nan]])
    write_depth_png16(tmp_path / "d.png", depth)
    raw = np.asarray(Image.open(tmp_path / "d.png"))
    assert raw.dtype == np.uint16 and raw[0, 2] == round(12.3456 * 256) and raw[1, 2] == 0
    back = read_depth_file(tmp_path / "d.png", "depth")
    finite = np.isfinite(depth)
    np.testing.assert_allclose(back[finite], depth[finite], atol=1 / 512)
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "eight.png")
    with pytest.raises(InputError, match="16-bit"):
        read_depth_file(tmp_path / "eight.png", "depth")
    with pytest.raises(InputError, match="'depth' or 'disparity'"):
        read_depth_file(tmp_path / "d.png", "auto")


def test_monodepth2_disparity_array_is_read_in_split_order(tmp_path):
    entries = [SplitEntry("a/b", i) for i in range(3)]
    disps = np.stack([np.full((192, 640), 0.01 * (i + 1), np.float32) for i in range(3)])
    np.save(tmp_path / "disps.npy", disps)
    source = PredictionSource(tmp_path / "disps.npy", "disparity", entries)
    for i in range(3):
        np.testing.assert_allclose(source.depth(i), 1.0 / (0.01 * (i + 1)), rtol=1e-6)
    with pytest.raises(InputError, match="holds 3 predictions but the split has 2"):
        PredictionSource(tmp_path / "disps.npy", "disparity", entries[:2])
    with pytest.raises(InputError, match="--pred-kind"):
        PredictionSource(tmp_path / "disps.npy", "inverse", entries)


@requires_shared
def test_exported_ground_truth_reads_back_exactly(tmp_path):
    entries = [SplitEntry("2011_09_26/2011_09_26_drive_0060_sync", i) for i in (0, 5)]
    entries.append(SplitEntry("2011_09_26/2011_09_26_drive_0023_sync", 2))
    frames = KittiFrames(entries, KITTI_RAW)
    export_ground_truth(tmp_path / "gt.npz", entries, lambda i: frames.ground_truth(i)[0])
    stored = GroundTruthFile(tmp_path / "gt.npz")
    assert len(stored) == 3 and stored.lines[0] == entries[0].line()
    for i in range(3):
        np.testing.assert_array_equal(stored.depth(i), frames.ground_truth(i)[0])
    with np.load(tmp_path / "gt.npz", allow_pickle=False) as data:  # plain arrays, no pickles
        assert set(data.files) == {"shapes", "offsets", "index", "depth", "lines"}


def test_failure_policies():
    nan = math.nan
    scales = [10.0, nan, 12.0, nan, 30.0, nan]
    seqs = ["a", "a", "a", "b", "b", "c"]
    assert _apply_policy(scales, seqs, "none")[1] != _apply_policy(scales, seqs, "none")[1]  # NaN stays
    assert _apply_policy(scales, seqs, "last") == [10.0, 10.0, 12.0, 12.0, 30.0, 30.0]
    median = _apply_policy(scales, seqs, "median")
    assert median[:5] == [10.0, 11.0, 12.0, 30.0, 30.0] and math.isnan(median[5])


def test_atomic_writes_get_the_permissions_of_a_plain_open(tmp_path):
    import os

    from roadscale.io import write_text

    write_text(tmp_path / "atomic.txt", "x")
    with open(tmp_path / "plain.txt", "w") as f:
        f.write("x")
    mode = lambda p: os.stat(p).st_mode & 0o777  # noqa: E731
    assert mode(tmp_path / "atomic.txt") == mode(tmp_path / "plain.txt")


@requires_shared
def test_frames_with_ground_truth_finds_scans_and_projected_depth():
    from roadscale.kitti import KittiRawLayout

    entries = KittiRawLayout(KITTI_RAW).frames_with_ground_truth()
    drives = {e.folder.split("/")[1]: 0 for e in entries}
    for e in entries:
        drives[e.folder.split("/")[1]] += 1
    # 0023 has only projected depth (7 frames), 0060 has scans (40 frames).
    assert drives == {"2011_09_26_drive_0023_sync": 7, "2011_09_26_drive_0060_sync": 40}
    frames = KittiFrames(entries, raw_root=KITTI_RAW)
    assert frames.ground_truth(0)[1] == "proj_depth"
    assert frames.ground_truth(len(entries) - 1)[1] == "velodyne"


def test_images_of_every_mode_are_read_as_their_colours(tmp_path):
    from roadscale.io import read_rgb

    ramp = np.linspace(0, 65535, 64 * 48).astype(np.uint16).reshape(48, 64)
    Image.fromarray(ramp).save(tmp_path / "sixteen.png")  # mode I;16
    rgb = read_rgb(tmp_path / "sixteen.png")
    assert rgb.dtype == np.uint8 and rgb.shape == (48, 64, 3)
    np.testing.assert_array_equal(rgb[..., 0], (ramp >> 8).astype(np.uint8))  # not all white
    assert rgb.min() == 0 and rgb.max() == 255
    colours = np.zeros((48, 64, 3), np.uint8)
    colours[:, 32:] = (10, 200, 30)
    Image.fromarray(colours).convert("P", palette=Image.Palette.ADAPTIVE, colors=4).save(tmp_path / "p.png")
    np.testing.assert_array_equal(read_rgb(tmp_path / "p.png"), colours)
    rgba = np.dstack([colours, np.full((48, 64), 128, np.uint8)])
    Image.fromarray(rgba).save(tmp_path / "rgba.png")
    np.testing.assert_array_equal(read_rgb(tmp_path / "rgba.png"), colours)
    # A float TIFF in 0-255 (not all white) and one in 0-1.
    grey = np.linspace(0, 255, 64 * 48).reshape(48, 64)
    Image.fromarray(grey.astype(np.float32)).save(tmp_path / "float255.tif")
    read = read_rgb(tmp_path / "float255.tif")
    np.testing.assert_array_equal(read[..., 1], np.round(grey).astype(np.uint8))
    Image.fromarray((grey / 255).astype(np.float32)).save(tmp_path / "float1.tif")
    np.testing.assert_allclose(read_rgb(tmp_path / "float1.tif")[..., 1], grey, atol=1)


def test_a_phone_jpeg_is_read_upright_as_its_exif_orientation_says(tmp_path):
    """Orientation 6: the stored pixels are turned 90 degrees clockwise to be upright; the size the
    header check gives and the pixels the network gets agree with the upright image."""
    from roadscale.io import read_rgb
    from roadscale.io.images import probe_image

    stored = np.zeros((48, 64, 3), np.uint8)
    stored[:, :8] = 255  # a white band down the stored image's left edge
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(stored).save(tmp_path / "phone.jpg", exif=exif, quality=95)
    rgb = read_rgb(tmp_path / "phone.jpg")
    assert rgb.shape == (64, 48, 3) and probe_image(tmp_path / "phone.jpg") == (64, 48)
    assert rgb[:8].mean() > 200 and rgb[16:].mean() < 30  # the band is now along the top
    Image.fromarray(stored).save(tmp_path / "phone.png", exif=exif)  # a PNG's eXIf chunk, before its pixels
    assert read_rgb(tmp_path / "phone.png").shape == (64, 48, 3)
    assert probe_image(tmp_path / "phone.png") == (64, 48)
    Image.fromarray(stored).save(tmp_path / "plain.jpg", quality=95)
    assert read_rgb(tmp_path / "plain.jpg").shape == (48, 64, 3) == (*probe_image(tmp_path / "plain.jpg"), 3)


def test_a_too_narrow_image_is_named_width_by_height(tmp_path):
    from roadscale.errors import InputError
    from roadscale.io import read_rgb
    from roadscale.io.images import probe_image

    Image.fromarray(np.zeros((375, 10, 3), np.uint8)).save(tmp_path / "strip.png")  # 10 wide, 375 tall
    for read in (probe_image, read_rgb):
        with pytest.raises(InputError, match="the image is 10x375; at least 32 pixels a side"):
            read(tmp_path / "strip.png")


def test_masks_with_the_road_in_any_channel_or_the_alpha(tmp_path):
    from roadscale.io import read_mask_png

    road = np.zeros((40, 60), bool)
    road[25:, 10:50] = True
    green = np.zeros((40, 60, 3), np.uint8)
    green[road] = (0, 255, 0)
    Image.fromarray(green).save(tmp_path / "green.png")
    np.testing.assert_array_equal(read_mask_png(tmp_path / "green.png"), road)
    alpha = np.zeros((40, 60, 4), np.uint8)
    alpha[..., 3] = road * 255  # black everywhere, the alpha holds the mask
    Image.fromarray(alpha).save(tmp_path / "alpha.png")
    np.testing.assert_array_equal(read_mask_png(tmp_path / "alpha.png"), road)
    opaque = np.dstack([green, np.full((40, 60), 255, np.uint8)])  # a constant alpha is ignored
    Image.fromarray(opaque).save(tmp_path / "opaque.png")
    np.testing.assert_array_equal(read_mask_png(tmp_path / "opaque.png"), road)
    Image.fromarray(green).convert("P", palette=Image.Palette.ADAPTIVE, colors=2).save(tmp_path / "pal.png")
    np.testing.assert_array_equal(read_mask_png(tmp_path / "pal.png"), road)
    labels = np.where(road, 7, 1).astype(np.uint8)
    Image.fromarray(labels).save(tmp_path / "labels.png")
    np.testing.assert_array_equal(read_mask_png(tmp_path / "labels.png", road_class=7), road)
    with pytest.raises(InputError, match="one channel"):
        read_mask_png(tmp_path / "green.png", road_class=7)


def test_a_cut_mkv_is_refused_before_any_output_and_its_end_takes_what_is_there(tmp_path):
    """Matroska and WebM give only the container's duration: a cut file must not pass for a short drive."""
    import re
    import subprocess
    import sys

    import av

    from roadscale.camera import Camera, write_camera_file
    from roadscale.pretrained import shipped_model_folder
    from roadscale.synth import SynthWorld

    camera = Camera(200.0, 200.0, 159.5, 47.5, 320, 96, camera_height=1.6)
    world = SynthWorld(seed=321, camera_height=1.6)
    frames = [world.render(k, camera.size, camera.K, lidar=False).rgb for k in range(30)]
    whole = tmp_path / "whole.mkv"
    container = av.open(str(whole), "w", format="matroska")
    stream = container.add_stream("libx264", rate=10)
    stream.height, stream.width, stream.pix_fmt = 96, 320, "yuv420p"
    for rgb in frames:
        container.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
    container.mux(stream.encode())
    container.close()
    cut = tmp_path / "drive.mkv"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    write_camera_file(tmp_path / "drive.yaml", camera)

    def predict(*extra):
        command = [sys.executable, "-m", "roadscale", "predict", str(cut), "--depth-model",
                   str(shipped_model_folder()), "-o", str(tmp_path / "out"), *extra]  # fmt: skip
        return subprocess.run(command, capture_output=True, text=True, timeout=300)

    refused = predict()
    assert refused.returncode == 2 and "cut off" in refused.stderr, refused.stderr
    assert not (tmp_path / "out").exists()
    end = re.search(r"--end (\d+\.\d\d)", refused.stderr).group(1)
    taken = predict("--end", end)
    assert taken.returncode == 0, taken.stderr
    rows = (tmp_path / "out" / "calibration.csv").read_text().splitlines()[1:]
    assert 8 <= len(rows) < 30  # what the cut file holds, and every frame of it up to --end
