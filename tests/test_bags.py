"""ROS bags in: ROS 1 and ROS 2 (SQLite, MCAP) bags written here with rosbags, real KITTI frames, and
`roadscale predict BAG` as a process; the metres equal those of the same frames given as PNGs."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared
from helpers import assert_one_line_refusal, run_predict, tree_digests
from PIL import Image as PILImage

from roadscale.errors import InputError
from roadscale.io.bag import decode_image, probe_bag, write_image_bag

rosbags = pytest.importorskip("rosbags", reason="the ros extra (rosbags) is not installed")

DRIVE = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
K_KITTI = [721.5377, 0.0, 609.5593, 0.0, 721.5377, 172.854, 0.0, 0.0, 1.0]
INTRINSICS = "721.5377,721.5377,609.5593,172.854"
MODEL = MODELS / "rtmonodepth-s" / "mono_640x192"


def write_bag(path: Path, frames, kind: str = "ros2", encoding: str = "rgb8", **options) -> Path:
    """A bag of ``frames`` with KITTI's K (``io.bag.write_image_bag``; stamps 100.0, 100.1, ... s)."""
    return write_image_bag(path, frames, np.array(K_KITTI).reshape(3, 3), kind=kind, encoding=encoding,
                           **options)  # fmt: skip


@pytest.fixture(scope="module")
def kitti_frames():
    if not DRIVE.is_dir():
        pytest.skip("../shared is absent")
    return [np.asarray(PILImage.open(DRIVE / f"{i:010d}.png").convert("RGB")) for i in (0, 1, 2)]


@requires_shared
@pytest.mark.parametrize(("kind", "encoding"), [("ros2", "rgb8"), ("mcap", "bgr8"), ("ros1", "png")])
def test_a_bag_gives_the_metres_of_the_same_frames_as_images(tmp_path, kitti_frames, kind, encoding):
    name = "drive.bag" if kind == "ros1" else "drive"
    bag = write_bag(tmp_path / name, kitti_frames, kind, encoding)
    if kind == "mcap":  # a bare .mcap file, as ros2 bag record -s mcap writes beside its metadata
        bag = next(bag.glob("*.mcap"))
    out = tmp_path / "out"
    proc = run_predict(bag, "--depth-model", MODEL, "--outputs", "depth", "-o", out)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(out / "calibration.csv")))
    assert [float(r["timestamp"]) for r in rows] == pytest.approx([100.0, 100.1, 100.2])
    assert [r["frame_index"] for r in rows] == ["0", "1", "2"]
    assert {r["camera"] for r in rows} == {f"{bag}:/cam/camera_info"}
    used = next(iter(json.loads((out / "manifest.json").read_text())["cameras"].values()))
    assert used["camera"]["fx"] == pytest.approx(721.5377) and used["camera"]["width"] == 1242
    # The same frames as PNG files with the same intrinsics: the same metres, to the bit.
    pngs = tmp_path / "pngs"
    pngs.mkdir()
    for k, rgb in enumerate(kitti_frames):
        PILImage.fromarray(rgb).save(pngs / f"{k}.png")
    ref = tmp_path / "ref"
    proc = run_predict(
        pngs, "--intrinsics", INTRINSICS, "--depth-model", MODEL, "--outputs", "depth", "-o", ref
    )
    assert proc.returncode == 0, proc.stderr
    stem = bag.stem if kind != "ros2" else bag.name
    for k in range(3):
        ours = np.load(out / "depth" / f"{stem}_{k:06d}.npy")
        assert np.array_equal(ours, np.load(ref / "depth" / f"{k}.npy"), equal_nan=True)


@requires_shared
def test_every_start_and_a_distorted_camera_info(tmp_path, kitti_frames):
    bag = write_bag(tmp_path / "drive", kitti_frames, distortion=(-0.05, 0.01, 0.0, 0.0, 0.0))
    out = tmp_path / "out"
    proc = run_predict(bag, "--depth-model", MODEL, "--outputs", "none", "--every", "2", "-o", out)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(out / "calibration.csv")))
    assert [r["frame_index"] for r in rows] == ["0", "2"]
    used = next(iter(json.loads((out / "manifest.json").read_text())["cameras"].values()))
    assert used["camera"]["distortion"][:2] == pytest.approx([-0.05, 0.01])
    later = tmp_path / "later"
    proc = run_predict(bag, "--depth-model", MODEL, "--outputs", "none", "--start", "0.15", "-o", later)
    assert proc.returncode == 0, proc.stderr
    assert [r["frame_index"] for r in csv.DictReader(open(later / "calibration.csv"))] == ["2"]


def _small_frames(n: int = 2):
    rows = np.linspace(40, 220, 96, dtype=np.uint8)[:, None, None]
    return [np.broadcast_to(rows, (96, 320, 3)).copy() for _ in range(n)]


@pytest.mark.parametrize(
    ("case", "extra", "fragment"),
    [
        ("two-topics", [], "2 image topics (/a/image_raw, /b/image_raw); choose one with --topic"),
        ("unknown-topic", ["--topic", "/c/image"], "no image topic /c/image; its image topics: /a/image_raw"),
        ("no-image-topic", [], "no image topic (sensor_msgs Image or CompressedImage)"),
        ("no-camera-info", [], "the bag has no CameraInfo for /cam/image_raw"),
        ("bad-info-topic", ["--camera-info-topic", "/x/camera_info"], "no CameraInfo topic /x/camera_info"),
        ("encoding", [], "image encoding 'yuv422' is not read here"),
        ("cut-short", [], "not a readable bag"),
    ],
)
def test_bad_bags_are_one_line_refusals(tmp_path, case, extra, fragment):
    frames = _small_frames()
    path = tmp_path / "in" / "drive.bag"
    path.parent.mkdir()
    if case in ("two-topics", "unknown-topic"):
        write_bag(path, frames, "ros1", topics=("/a/image_raw", "/b/image_raw"))
    elif case == "no-image-topic":
        write_bag(path, frames, "ros1", topics=())
    elif case == "no-camera-info":
        write_bag(path, frames, "ros1", info_topic=None)
    elif case == "encoding":
        write_bag(path, frames, "ros1", encoding="yuv422")
    else:
        write_bag(path, frames, "ros1")
        if case == "cut-short":
            data = path.read_bytes()
            path.write_bytes(data[: len(data) // 2])
    before = tree_digests(tmp_path)
    proc = run_predict(path, "--depth-model", "shipped", "-o", tmp_path / "out", *extra)
    assert proc.returncode == 2
    assert_one_line_refusal(SimpleNamespace(err=proc.stderr, out=proc.stdout), fragment)
    assert tree_digests(tmp_path) == before  # nothing written


def test_raw_encodings_decode_to_rgb():
    rgb = np.random.default_rng(0).integers(0, 256, (4, 6, 3), dtype=np.uint8)

    def message(encoding, pixels, step, big=0):
        return SimpleNamespace(encoding=encoding, height=4, width=6, step=step, is_bigendian=big,
                               data=np.ascontiguousarray(pixels).ravel().view(np.uint8))  # fmt: skip

    image = "sensor_msgs/msg/Image"
    assert np.array_equal(decode_image(message("rgb8", rgb, 18), image, "t"), rgb)
    assert np.array_equal(decode_image(message("bgr8", rgb[:, :, ::-1], 18), image, "t"), rgb)
    rgba = np.concatenate([rgb, np.full((4, 6, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(decode_image(message("rgba8", rgba, 24), image, "t"), rgb)
    # Rows padded past the pixels (step > width x bytes) are cut off.
    padded = np.concatenate([rgb.reshape(4, 18), np.zeros((4, 6), np.uint8)], axis=1)
    assert np.array_equal(decode_image(message("rgb8", padded, 24), image, "t"), rgb)
    grey = rgb[:, :, 0]
    assert np.array_equal(
        decode_image(message("mono8", grey, 6), image, "t"), np.repeat(grey[:, :, None], 3, 2)
    )
    wide = (grey.astype(np.uint16) * 256).astype(">u2")
    assert np.array_equal(decode_image(message("mono16", wide, 12, big=1), image, "t")[:, :, 0], grey)
    bayer = decode_image(message("bayer_rggb8", grey, 6), image, "t")
    assert bayer.shape == (4, 6, 3) and bayer.dtype == np.uint8
    with pytest.raises(InputError, match="cut short"):
        decode_image(message("rgb8", rgb[:2], 18), image, "t")


def test_a_ros2_bag_folder_is_one_input_and_probed(tmp_path):
    bag = write_bag(tmp_path / "drive", _small_frames(3), "ros2")
    info = probe_bag(bag)
    assert (info.topic, info.count, info.size, info.info_topic) == (
        "/cam/image_raw",
        3,
        (96, 320),
        "/cam/camera_info",
    )
    assert info.camera_info["k"][0] == pytest.approx(721.5377) and info.first_stamp == pytest.approx(100.0)
    assert info.rate == pytest.approx(10.0, rel=0.01)
    shutil.rmtree(bag)


def test_a_camera_file_beside_the_bag_wins_and_calibrate_height_asks_for_a_speed_the_bag_lacks(tmp_path):
    bag = write_bag(tmp_path / "drive.bag", _small_frames(2), "ros1")
    (tmp_path / "drive.yaml").write_text("width: 320\nheight: 96\nfx: 250\nfy: 250\ncx: 160\ncy: 48\n")
    out = tmp_path / "out"
    proc = run_predict(bag, "--depth-model", "shipped", "--outputs", "none", "-o", out)
    assert proc.returncode == 0, proc.stderr
    used = next(iter(json.loads((out / "manifest.json").read_text())["cameras"].values()))
    assert used["source"] == str(tmp_path / "drive.yaml") and used["camera"]["fx"] == 250.0
    camera = tmp_path / "cam.yaml"
    command = [sys.executable, "-m", "roadscale", "calibrate-height", str(bag), "--depth-model", "shipped",
               "-o", str(camera)]  # fmt: skip
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert_one_line_refusal(
        SimpleNamespace(err=proc.stderr, out=proc.stdout), "no speed topic (nav_msgs/Odometry"
    )
    assert not camera.exists()


@requires_shared
def test_mcap_out_holds_the_runs_metres_with_the_frames_stamps(tmp_path, kitti_frames):
    """--mcap-out, read back with rosbags: a 32FC1 depth image per frame equal to depth/NAME.npy, its
    CameraInfo, the calibration row as JSON, and the frames' PLY clouds as PointCloud2, each at the
    input message's header stamp."""
    from rosbags.highlevel import AnyReader

    from roadscale.io.pointcloud import read_ply

    bag = write_bag(tmp_path / "drive.bag", kitti_frames, "ros1", "jpeg")
    out, mcap = tmp_path / "out", tmp_path / "depth.mcap"
    proc = run_predict(bag, "--depth-model", MODEL, "--outputs", "none", "--mcap-out", mcap, "-o", out,
                       "--pointcloud", "--pointcloud-every", "2")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(out / "calibration.csv")))
    depths, infos, calibrations, clouds = {}, {}, {}, {}
    with AnyReader([mcap]) as reader:
        for connection, time_ns, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            stamp = time_ns * 1e-9
            header = getattr(message, "header", None)  # the images' header stamps are the log times
            assert header is None or header.stamp.sec + header.stamp.nanosec * 1e-9 == pytest.approx(stamp)
            if connection.topic == "/roadscale/depth":
                assert message.encoding == "32FC1"
                depths[round(stamp, 3)] = np.frombuffer(bytes(message.data), "<f4").reshape(375, 1242)
            elif connection.topic == "/roadscale/camera_info":
                infos[round(stamp, 3)] = np.asarray(message.k).reshape(3, 3)
            elif connection.topic == "/roadscale/points":
                assert [f.name for f in message.fields] == ["x", "y", "z", "rgb"] and message.point_step == 16
                clouds[round(stamp, 3)] = np.frombuffer(bytes(message.data), "<f4").reshape(-1, 4)
            else:
                calibrations[round(stamp, 3)] = json.loads(message.data)
    assert sorted(depths) == sorted(infos) == sorted(calibrations) == [100.0, 100.1, 100.2]
    assert sorted(clouds) == [100.0, 100.2]  # --pointcloud-every 2
    points, colours = read_ply(out / "pointcloud" / "drive_000002.ply")
    assert len(points) > 10000 and np.array_equal(clouds[100.2][:, :3], points)
    packed = clouds[100.2][:, 3].view("<u4")
    assert np.array_equal(np.stack([packed >> 16, (packed >> 8) & 255, packed & 255], 1), colours)
    for k, row in enumerate(rows):
        stamp = round(float(row["timestamp"]), 3)
        assert np.array_equal(depths[stamp], np.load(out / "depth" / f"drive_{k:06d}.npy"), equal_nan=True)
        assert infos[stamp][0, 0] == pytest.approx(721.5377)
        assert calibrations[stamp]["scale"] == pytest.approx(float(row["scale"]), rel=1e-12)
